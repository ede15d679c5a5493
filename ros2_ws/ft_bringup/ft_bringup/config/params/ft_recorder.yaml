# Parameters of the ft_recorder node (ros2 run ... --ros-args --params-file THIS_FILE [-p scenario_file:=PATH]).
# 'ft run --runner graph' writes a copy per run with scenario_file (and output_path) filled in.
ft_recorder:
  ros__parameters:
    use_sim_time: true
    # the resolved scenario YAML (e.g. the scenario.yaml of a run directory); required
    scenario_file: ""
    # the nodes of this graph: readiness waits for their endpoints to match
    graph_nodes: [ft_simulator, ft_controller, ft_supervisor, ft_planner, ft_recorder]
    # the MCAP file to write (rosbag2 layout); required
    output_path: ""
    # after SIGINT/SIGTERM: keep draining until no message for drain_idle_s (at most drain_max_s), wall s
    drain_idle_s: 0.3
    drain_max_s: 30.0
