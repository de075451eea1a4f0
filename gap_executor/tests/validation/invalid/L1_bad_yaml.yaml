# L1: the flow mapping of 'done' is never closed
version: 3
nodes:
  done: {type: end, status: success
edges: [[START, done]]
