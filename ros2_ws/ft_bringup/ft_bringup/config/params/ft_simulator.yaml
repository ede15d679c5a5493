# Parameters of the ft_simulator node (ros2 run ... --ros-args --params-file THIS_FILE [-p scenario_file:=PATH]).
# 'ft run --runner graph' writes a copy per run with scenario_file (and output_path) filled in.
ft_simulator:
  ros__parameters:
    use_sim_time: true
    # the resolved scenario YAML (e.g. the scenario.yaml of a run directory); required
    scenario_file: ""
    # the nodes of this graph: readiness waits for their endpoints to match
    graph_nodes: [ft_simulator, ft_controller, ft_supervisor, ft_planner, ft_recorder]
    # outside subscriptions every contract publisher also waits for before the start (0: none)
    extra_subscribers: 0
    # outside nodes that must also report ready on /ft/graph/ready before step 0
    wait_for_nodes: [""]
    # wall seconds the simulator waits for the answers of one step before it brakes every joint,
    # reports the silent peer on /diagnostics and exits with code 3
    peer_timeout_s: 1.0
    # wall seconds for every node of graph_nodes to report ready (else exit code 4)
    startup_timeout_s: 60.0
    # 0: as fast as the lockstep goes; R > 0: paced at R x real time
    rate: 0.0
    # keep the node (and /clock) alive after the last step until SIGINT (ft launch)
    hold_at_end: false
    # optional JSON file: steps done and the lockstep loop's wall time
    timing_file: ""
