# One named value of a diagnostic status.
string key # what the value is, e.g. "calls served"
string value # the value, as text
