# One tool served over ROS 2 (an entry of ToolCatalog).

# Flat dispatch name "<namespace>.<function>", e.g. "robot.get_ee_pose".
string name

# What the tool does, for people and planners.
string description

# JSON Schema of the argument object (type: object, properties, required, additionalProperties).
string input_schema_json

# Guard and catalog tags, e.g. "perception", "planning", "sim_step", "privileged".
string[] tags

# Fully qualified name of the gap_msgs/srv/CallTool service that runs it,
# e.g. "/gap/tool/robot/get_ee_pose".
string service
