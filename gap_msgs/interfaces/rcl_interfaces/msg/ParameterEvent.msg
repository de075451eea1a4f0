# Published on /parameter_events whenever a node's parameters change.

# When the change happened.
builtin_interfaces/Time stamp

# The fully qualified name of the node whose parameters changed.
string node

# Parameters that were declared, changed or deleted.
Parameter[] new_parameters
Parameter[] changed_parameters
Parameter[] deleted_parameters
