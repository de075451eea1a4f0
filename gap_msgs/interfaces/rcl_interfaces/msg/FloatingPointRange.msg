# The allowed values of a double parameter: from_value to to_value (both included), and if step
# is not 0, only from_value + n * step (to_value is always allowed).
float64 from_value
float64 to_value
float64 step
