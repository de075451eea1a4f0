# A transition with the state it starts from and the state it leads to.
Transition transition

# The state the transition starts from.
State start_state

# The state the transition leads to.
State goal_state
