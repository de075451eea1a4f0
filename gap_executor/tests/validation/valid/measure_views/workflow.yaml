# spec §13, example C: router with Send fan-out
# The YAML twin of workflow.json (the tests check both load to the same document).
version: 3
meta: {name: measure_views}
nodes:
  survey: {type: subgraph, ref: survey_sg}
  done: {type: end, status: success}
  abort: {type: end, status: failure}
edges:
- [START, survey]
conditional_edges:
  survey:
    router_field: exit
    mapping: {measured: done, error: abort}
subgraphs:
  survey_sg:
    skill: generic
    outputs:
      widths: {$ref: merge.widths}
    nodes:
      snap: {type: tool, tool: robot.get_observation}
      fan:
        type: router
        script: scripts/survey_sg/fan.rhai
        inputs:
          cameras: {$ref: snap.cameras}
      measure:
        type: script
        script: scripts/survey_sg/measure.rhai
        inputs:
          cameras: {$ref: snap.cameras}
          view: 0
      merge:
        type: script
        script: scripts/survey_sg/merge.rhai
        inputs:
          per_view: {$ref: fan}
      measured: {type: noop}
    edges:
    - [START, snap]
    - [snap, fan]
    - [fan, measure]
    - [measure, merge]
    - [merge, measured]
    - [measured, END]
    exit:
      router_field: null
      success_values: [measured]
    on_error: error
