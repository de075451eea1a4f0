# The status of a set of components (what /diagnostics carries).
std_msgs/Header header # the time of the report
DiagnosticStatus[] status # one entry per reported component
