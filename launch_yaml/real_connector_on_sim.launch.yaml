# The real connector on the simulator: sim_node as the robot's driver stack (serving only its
# sim.* and perception.* tools) and real_connector_node serving robot.* on top of its joint
# states, cameras, tf, FollowJointTrajectory and GripperCommand — the shape of a robot
# deployment, without a robot (docs/real_robot.md).
#
#   ros2 launch launch_yaml/real_connector_on_sim.launch.yaml task:=tabletop/pick_place/1:1
#   gap launch launch_yaml/real_connector_on_sim.launch.yaml
#
# Run from the repository root (the default config path is relative to it).
launch:
  - arg: {name: task, default: "tabletop/pick_place/1:1", description: "FAMILY/TASK[:SEED] to load"}
  - arg: {name: config, default: "gap_connector_real/config/sim_panda.yaml", description: "the real connector's config"}
  - node:
      pkg: gap_connector_sim
      exec: sim_node
      name: sim_node
      args: "--sim $(var task)"
      param:
        - {name: serve_tools, value: [sim, perception]}
  - node:
      pkg: gap_connector_real
      exec: real_connector_node
      name: real_connector_node
      param:
        - {name: config, value: $(var config)}
