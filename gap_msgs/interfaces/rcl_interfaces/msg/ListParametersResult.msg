# The answer of ListParameters.

# The names of the parameters found.
string[] names

# The distinct prefixes ("namespaces", the part before the last '.') of those names.
string[] prefixes
