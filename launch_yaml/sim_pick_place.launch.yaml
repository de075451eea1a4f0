# The pick-and-place graph against the simulator as two ROS 2 nodes: sim_node (the robot's
# driver stack, from sim.launch.yaml) and run_graph, which finds the robot's tools on DDS
# (/gap/tool_catalog) instead of linking the simulator. The launch ends when the graph run
# does (run_graph has on_exit: shutdown); the trace goes to trace_dir.
#
#   gap launch launch_yaml/sim_pick_place.launch.yaml task:=tabletop/pick_place/3:7
#   ros2 launch launch_yaml/sim_pick_place.launch.yaml trace_dir:=/tmp/pick_place_trace
#
# Needs both binaries built (cargo build -p gap_connector_sim --bin sim_node and
# cargo build -p gap_executor --bin run_graph) or installed with colcon.
launch:
  - arg: {name: task, default: "tabletop/pick_place/0:1", description: "FAMILY/TASK[:SEED] the simulator loads"}
  - arg: {name: namespace, default: "/", description: "namespace of both nodes"}
  - arg: {name: workflow, default: "$(dirname)/../examples/pick_place", description: "workflow file or directory to run"}
  - arg: {name: trace_dir, default: "outputs/sim_pick_place", description: "where run_graph writes the trace"}
  - include:
      file: "$(dirname)/sim.launch.yaml"
      arg:
        - {name: task, value: "$(var task)"}
        - {name: namespace, value: "$(var namespace)"}
  - node:
      pkg: gap_executor
      exec: run_graph
      name: run_graph
      namespace: $(var namespace)
      args: "$(var workflow) --ros --trace-dir $(var trace_dir)"
      on_exit: shutdown
