# The tools one node serves. Published on /gap/tool_catalog with transient-local durability, one
# message per serving node (a later message from the same node replaces the earlier one).

# When this catalog was published.
builtin_interfaces/Time stamp

# Fully qualified name of the serving node, e.g. "/gap_sim". Receivers key catalogs by it.
string node

# Every tool the node serves, each with its CallTool service name.
ToolInfo[] tools
