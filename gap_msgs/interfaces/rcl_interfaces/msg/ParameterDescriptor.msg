# What a parameter is: its name, type, documentation and constraints (for `ros2 param describe`).

# The parameter's name.
string name

# Its type, a ParameterType constant.
uint8 type

# What the parameter does, for people and introspection tools.
string description

# Constraints the fields below cannot express, in plain words.
string additional_constraints

# True when the value cannot be changed after the parameter was declared.
bool read_only false

# True when a set may change the type of the value.
bool dynamic_typing false

# At most one of these two ranges is given, and only for a double or an integer parameter.
FloatingPointRange[<=1] floating_point_range
IntegerRange[<=1] integer_range
