# The status of one component of the robot.

# Levels of operation.
byte OK=0
byte WARN=1
byte ERROR=2
byte STALE=3

# One of the levels above.
byte level
# What is reported on, e.g. "gap_sim: joint_states rate".
string name
# A description of the status.
string message
# The hardware the status is about (a serial number, a device name, ...).
string hardware_id
# Named values that describe the status.
KeyValue[] values
