# Consecutive events of a run, published together on /gap/events: whatever the executor emitted
# since the previous batch (usually the events of one super-step).

# header.stamp: when the batch was published; header.frame_id is unused (empty).
std_msgs/Header header

# The run the events belong to.
string run_id

# Batch counter of the run, from 0.
uint32 step

# The events in seq order.
NodeEvent[] events
