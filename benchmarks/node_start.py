"""Node start time, and the part of it that is the scenario: each lockstep node in a fresh process.

For each of the four lockstep nodes, a fresh interpreter imports the node module, opens a ROS context
(a free domain), builds the node from a shipped parameter file (which loads and validates the run's
``scenario.yaml``) and exits. Printed per node (best of ``--repeat``): the import, the node's
construction, and, inside that, the scenario load (read + parse + validate + typed object) [ms].

    .venv/bin/python benchmarks/node_start.py [--scenario serial_paper_gain1] [--repeat 3]

Numbers depend on the machine's load: ``uptime`` is printed beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import importlib
module, cls, params = sys.argv[1], sys.argv[2], sys.argv[3]
mod = importlib.import_module(module)
from ft_node_runtime import node_common
import ft_scenario.scenario as S
t1 = time.perf_counter()
loads = []
real = S.load_scenario
def timed(*a, **k):
    t = time.perf_counter()
    try:
        return real(*a, **k)
    finally:
        loads.append(time.perf_counter() - t)
S.load_scenario = timed
ctx = node_common.init_context(["x", "--ros-args", "--params-file", params])
t2 = time.perf_counter()
node = getattr(mod, cls)(ctx)
t3 = time.perf_counter()
node.destroy_node()
print(json.dumps({"import_ms": 1e3 * (t1 - t0), "context_ms": 1e3 * (t2 - t1), "node_ms": 1e3 * (t3 - t2),
                  "scenario_ms": 1e3 * sum(loads)}))
"""

NODES = {
    "simulator": ("ft_sim.simulator_node", "SimulatorNode"),
    "controller": ("ft_controller.controller_node", "ControllerNode"),
    "supervisor": ("ft_supervisor.supervisor_node", "SupervisorNode"),
    "planner": ("ft_supervisor.planner_node", "PlannerNode"),
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="serial_paper_gain1")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    from domain_coordinator import domain_id  # noqa: PLC0415

    from ft_bringup.graph_runner import write_params  # noqa: PLC0415
    from ft_msgs_py import topics as T  # noqa: PLC0415
    from ft_scenario.scenario import dump_scenario, load_scenario  # noqa: PLC0415

    graph = [T.SIMULATOR_NODE, T.CONTROLLER_NODE, T.SUPERVISOR_NODE, T.PLANNER_NODE]
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    with tempfile.TemporaryDirectory() as tmp, domain_id() as domain:
        scenario_file = Path(tmp) / "scenario.yaml"
        dump_scenario(load_scenario(args.scenario), scenario_file)
        params = write_params(Path(tmp) / "params", scenario_file, graph, mcap_path=None,
                              timing_file=Path(tmp) / "timing.json")
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
        print(f"{'node':<11} {'import':>8} {'context':>8} {'node':>8} {'scenario':>9}  [ms, best of {args.repeat}]")
        for label, (module, cls) in NODES.items():
            node_name = {"simulator": T.SIMULATOR_NODE, "controller": T.CONTROLLER_NODE,
                         "supervisor": T.SUPERVISOR_NODE, "planner": T.PLANNER_NODE}[label]
            runs = []
            for _ in range(args.repeat):
                out = subprocess.run([sys.executable, "-c", CHILD, module, cls, str(params[node_name])],
                                     capture_output=True, text=True, env=env, timeout=120)
                if out.returncode != 0:
                    print(out.stderr, file=sys.stderr)
                    return 1
                runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
            best = {k: min(r[k] for r in runs) for k in runs[0]}
            print(f"{label:<11} {best['import_ms']:8.0f} {best['context_ms']:8.0f} {best['node_ms']:8.0f} "
                  f"{best['scenario_ms']:9.1f}")
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
