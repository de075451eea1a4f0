# spec §12, example B: on_error and a field-routed conditional edge
# The YAML twin of workflow.json (the tests check both load to the same document).
version: 3
meta: {name: fetch_cup}
nodes:
  find: {type: subgraph, ref: find_sg}
  grab: {type: subgraph, ref: grab_sg}
  done: {type: end, status: success}
  no_cup: {type: end, status: failure}
  abort:
    type: end
    status: failure
    recovery:
    - tool: robot.open_gripper
      inputs: {settle_steps: 30}
    - {tool: robot.go_home}
edges:
- [START, find]
conditional_edges:
  find:
    router_field: exit
    mapping: {seen: grab, absent: no_cup, crashed: abort}
  grab:
    router_field: exit
    mapping: {holding: done, failed: abort}
subgraphs:
  find_sg:
    skill: perceiving-objects
    outputs:
      cup_obb: {$ref: fit.obb}
    nodes:
      look: {type: tool, tool: robot.get_observation}
      detect:
        type: script
        script: scripts/find_sg/detect.rhai
        inputs:
          observation: {$ref: look}
          label: blue cup
      fit:
        type: tool
        tool: geometry.filter_and_compute_obb
        inputs:
          points: {$ref: detect.points}
      seen: {type: noop}
      absent: {type: noop}
    edges:
    - [START, look]
    - [look, detect]
    - [fit, seen]
    - [seen, END]
    - [absent, END]
    conditional_edges:
      detect:
        router_field: verdict
        mapping: {hit: fit, miss: absent}
    exit:
      router_field: null
      success_values: [seen, absent]
    on_error: crashed
  grab_sg:
    skill: grasping-direct-ik
    inputs: {cup_obb: OrientedBoundingBox}
    nodes:
      open: {type: tool, tool: robot.open_gripper}
      aim:
        type: script
        script: scripts/grab_sg/aim.rhai
        inputs:
          obb: {$ref: in.cup_obb}
      reach:
        type: tool
        tool: robot.go_to_pose
        inputs:
          pose: {$ref: aim.grasp_pose}
          tolerance: 0.005
          max_steps: 300
      shut: {type: tool, tool: robot.close_gripper}
      holding: {type: noop}
    edges:
    - [START, open]
    - [open, aim]
    - [aim, reach]
    - [reach, shut]
    - [shut, holding]
    - [holding, END]
    exit:
      router_field: null
      success_values: [holding]
    on_error: failed
