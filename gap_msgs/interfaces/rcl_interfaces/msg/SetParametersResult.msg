# The outcome of setting a parameter (or of an atomic set of several).
bool successful

# Why the set was refused, when it was; may be empty on success.
string reason
