# The deployment shape of a real robot, rehearsed on the simulator: sim_node acts as the robot's
# driver stack (joint states, controllers, cameras) and serves only sim.* and perception.*;
# real_connector_node maps robot.* onto that driver from its YAML config; run_graph runs the
# pick-and-place graph against both over DDS. The launch ends when the graph run does.
#
#   gap launch launch_yaml/real_connector_pick_place.launch.yaml task:=tabletop/posvar/3:3
launch:
  - arg: {name: task, default: "tabletop/pick_place/1:1", description: "FAMILY/TASK[:SEED] to load"}
  - arg: {name: config, default: "$(find-pkg-share gap_connector_real)/config/sim_panda.yaml", description: "the real connector's config"}
  - arg: {name: workflow, default: "$(dirname)/../examples/pick_place", description: "workflow file or directory to run"}
  - arg: {name: trace_dir, default: "outputs/real_connector_pick_place", description: "where run_graph writes the trace"}
  - include:
      file: "$(dirname)/real_connector_on_sim.launch.yaml"
      arg:
        - {name: task, value: "$(var task)"}
        - {name: config, value: "$(var config)"}
  - node:
      pkg: gap_executor
      exec: run_graph
      name: run_graph
      args: "$(var workflow) --ros --discover-timeout 60 --trace-dir $(var trace_dir)"
      on_exit: shutdown
