# Parameters of the ft_controller node (ros2 run ... --ros-args --params-file THIS_FILE [-p scenario_file:=PATH]).
# 'ft run --runner graph' writes a copy per run with scenario_file (and output_path) filled in.
ft_controller:
  ros__parameters:
    use_sim_time: true
    # the resolved scenario YAML (e.g. the scenario.yaml of a run directory); required
    scenario_file: ""
    # the nodes of this graph: readiness waits for their endpoints to match
    graph_nodes: [ft_simulator, ft_controller, ft_supervisor, ft_planner, ft_recorder]
    # outside subscriptions every contract publisher also waits for before the start (0: none)
    extra_subscribers: 0
