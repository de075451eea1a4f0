# The allowed values of an integer parameter: from_value to to_value (both included), and if step
# is not 0, only from_value + n * step (to_value is always allowed).
int64 from_value
int64 to_value
uint64 step
