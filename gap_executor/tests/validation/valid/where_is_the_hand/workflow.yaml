# spec §11, example A: linear tool chain
# The YAML twin of workflow.json (the tests check both load to the same document).
version: 3
meta: {name: where_is_the_hand}
nodes:
  probe: {type: subgraph, ref: probe_sg}
  finish: {type: end, status: success}
edges:
- [START, probe]
conditional_edges:
  probe:
    router_field: exit
    mapping: {read: finish}
subgraphs:
  probe_sg:
    skill: generic
    outputs:
      hand_pose: {$ref: hand.pose}
      cam_pose: {$ref: cam.pose}
    nodes:
      frame: {type: tool, tool: robot.get_observation}
      cam:
        type: tool
        tool: robot.get_camera_pose
        inputs:
          camera_name: {$ref: frame.cameras.0.name}
      hand:
        type: tool
        tool: robot.get_ee_pose
        inputs: {arm_id: 0}
      read: {type: noop}
    edges:
    - [START, frame]
    - [frame, cam]
    - [cam, hand]
    - [hand, read]
    - [read, END]
    exit:
      router_field: null
      success_values: [read]
