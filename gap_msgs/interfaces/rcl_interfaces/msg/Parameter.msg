# One parameter: its name and its value.
string name
ParameterValue value
