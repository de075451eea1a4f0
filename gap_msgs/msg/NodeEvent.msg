# One event of a graph run, as written to dag_trace.json. Published on /gap/events (inside a
# NodeEventArray) and sent as RunGraph feedback.

# event_type values written by gap_executor (others may be added; receivers ignore unknown ones)
string EVENT_RUN_STARTED="run_started"
string EVENT_RUN_FINISHED="run_finished"
string EVENT_NODE_REGISTERED="node_registered"
string EVENT_EDGE_REGISTERED="edge_registered"
string EVENT_NODE_STARTED="node_started"
string EVENT_INPUTS_RECORDED="inputs_recorded"
string EVENT_REQUEST_RECORDED="request_recorded"
string EVENT_OUTPUT_RECORDED="output_recorded"
string EVENT_ERROR_RECORDED="error_recorded"
string EVENT_NODE_SKIPPED="node_skipped"
string EVENT_CONDITION_EVALUATED="condition_evaluated"

# When the event happened (wall clock, or sim time under use_sim_time).
builtin_interfaces/Time stamp

# The run this event belongs to (as in the trace directory name).
string run_id

# Position of the event in its run, from 0, without gaps.
uint64 seq

# What happened, one of the EVENT_* values.
string event_type

# Graph node the event is about; empty for run-level events.
string node_id
string node_name

# Node or run status after the event ("pending", "running", "error", "skipped",
# "success", "failure", "cancelled"); empty when the event does not change it.
string status

# Event-specific details as a JSON object ("{}" when none); large arrays are summarised.
string detail_json
