# Published on ~/transition_event each time the node's state changes.

# When the transition happened, in nanoseconds.
uint64 timestamp

# The transition taken.
Transition transition

# The state before.
State start_state

# The state after.
State goal_state
