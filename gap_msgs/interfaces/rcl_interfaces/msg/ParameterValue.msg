# The value of a parameter. `type` (a ParameterType constant) says which one of the value fields
# below is meaningful; the others keep their defaults.
uint8 type

# Used for PARAMETER_BOOL.
bool bool_value

# Used for PARAMETER_INTEGER.
int64 integer_value

# Used for PARAMETER_DOUBLE.
float64 double_value

# Used for PARAMETER_STRING.
string string_value

# Used for PARAMETER_BYTE_ARRAY.
byte[] byte_array_value

# Used for PARAMETER_BOOL_ARRAY.
bool[] bool_array_value

# Used for PARAMETER_INTEGER_ARRAY.
int64[] integer_array_value

# Used for PARAMETER_DOUBLE_ARRAY.
float64[] double_array_value

# Used for PARAMETER_STRING_ARRAY.
string[] string_array_value
