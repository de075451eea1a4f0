# A state of the managed-node (lifecycle) state machine, see
# http://design.ros2.org/articles/node_lifecycle.html

# Primary states: a node rests in one of these, and transitions are requested from them.

# The state has not been set yet.
uint8 PRIMARY_STATE_UNKNOWN = 0

# The state right after the node is created.
uint8 PRIMARY_STATE_UNCONFIGURED = 1

# Configured, but not processing.
uint8 PRIMARY_STATE_INACTIVE = 2

# The main state: the node processes data, answers requests and produces output.
uint8 PRIMARY_STATE_ACTIVE = 3

# The state the node ends in, just before it is destroyed.
uint8 PRIMARY_STATE_FINALIZED = 4

# Transition states: the node is in one of these while a transition's callback runs.

# on_configure runs: load the configuration, set up.
uint8 TRANSITION_STATE_CONFIGURING = 10

# on_cleanup runs: clear all state, back to as-created. Failing goes to ErrorProcessing.
uint8 TRANSITION_STATE_CLEANINGUP = 11

# on_shutdown runs: clean up before destruction. Entered from any primary state but
# Finalized; the state it came from is passed to the callback.
uint8 TRANSITION_STATE_SHUTTINGDOWN = 12

# on_activate runs: final preparations to start processing (e.g. acquire hardware held only
# while active). Lengthy preparation belongs in on_configure.
uint8 TRANSITION_STATE_ACTIVATING = 13

# on_deactivate runs: undo what on_activate did.
uint8 TRANSITION_STATE_DEACTIVATING = 14

# on_error runs: errors are handled here. It can be entered from every state that runs user
# code. Success returns to Unconfigured; otherwise the node goes to Finalized.
uint8 TRANSITION_STATE_ERRORPROCESSING = 15

# One of the ids above.
uint8 id

# The state's text label.
string label
