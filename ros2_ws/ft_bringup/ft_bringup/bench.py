"""``ft bench``: the graph's wall time against bare rclpy round trips between two processes.

Measures (wall clock, on this machine):
1. ``serial_paper_gain1`` through the graph at its 1 kHz step with recording, ``--processes separate``;
2. the same, ``--processes composed`` (the nodes' topics in-process, ``ft_node_runtime.local_bus``), and
   composed with every message over DDS (``--no-intra-process``), for comparison;
3. the same number of bare round trips between two processes: a ``ping`` process publishes a
   sensor_msgs/JointState and waits for the ``pong`` process's std_msgs/Float64MultiArray answer,
   one at a time, on the same executor the nodes use (EventsExecutor; the pong spun in slices as the
   nodes are, the ping by ``spin_once`` until its answer is in);
4. for reference, the direct runner (the same cores and recording in one loop, no middleware).
Prints all and the ratios against the targets (separate within 2x of the bare round trips and under
5 s; composed under 1.5 s), met or not. Times exclude process start-up and discovery: the graph's is
the simulator's lockstep loop, step 0 to the last step (graph/timing.json); the bare one the ping
loop. Also printed: the whole run's wall time and the child processes' CPU seconds (with start-up).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ft_bringup import process_tools
from ft_scenario.model import Scenario

PING_TOPIC = "/ft_bench/ping"
PONG_TOPIC = "/ft_bench/pong"
BENCH_SCENARIO = "serial_paper_gain1"


def _qos():  # noqa: ANN202
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _role_main(role: str, count: int, executor_kind: str, n_joints: int, timeout_s: float) -> int:
    """One side of the bare round-trip benchmark (a child process). ``ping`` prints a JSON result."""
    from rclpy.task import Future
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from ft_node_runtime import node_common

    stop = node_common.StopRequest().install()
    context = node_common.init_context(sys.argv)
    node = node_common.GraphNode(f"ft_bench_{role}", context=context)
    executor = node_common.make_executor(context, executor_kind)
    executor.add_node(node)
    code = 0
    try:
        if role == "pong":
            pub = node.create_publisher(Float64MultiArray, PONG_TOPIC, _qos())
            answer = Float64MultiArray(data=[0.0] * n_joints)

            def on_ping(msg: JointState) -> None:
                answer.data = [float(msg.header.stamp.nanosec)] + list(msg.position[1:])
                pub.publish(answer)

            node.create_subscription(JointState, PING_TOPIC, on_ping, _qos())
            never = Future()  # spun as the nodes spin (node_common.run_nodes)
            while not stop.requested:
                executor.spin_until_future_complete(never, timeout_sec=node_common.TICK_PERIOD_S)
            return 0
        pub = node.create_publisher(JointState, PING_TOPIC, _qos())
        got = {"last": -1}

        def on_pong(msg: Float64MultiArray) -> None:
            got["last"] = int(msg.data[0])

        sub = node.create_subscription(Float64MultiArray, PONG_TOPIC, on_pong, _qos())
        ok = node_common.spin_until(
            executor, lambda: pub.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1,
            timeout_s, stop)
        if not ok:
            print(json.dumps({"error": "pong never matched"}), flush=True)
            return 4
        msg = JointState(name=[f"j{i}" for i in range(n_joints)], position=[0.1] * n_joints,
                         velocity=[0.0] * n_joints, effort=[0.0] * n_joints)
        t0 = time.perf_counter()
        for i in range(count):
            msg.header.stamp.nanosec = i
            pub.publish(msg)
            if not node_common.spin_until(executor, lambda i=i: got["last"] == i, timeout_s, stop,
                                          spin_timeout_s=timeout_s):
                print(json.dumps({"error": f"no answer to round trip {i}"}), flush=True)
                return 3
        elapsed = time.perf_counter() - t0
        print(json.dumps({"round_trips": count, "wall_s": elapsed}), flush=True)
        return code
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        context.try_shutdown()
        stop.restore()


def bare_round_trips(count: int, *, domain_id: int, executor_kind: str = "events", n_joints: int = 3,
                     timeout_s: float = 30.0) -> float:
    """Wall time [s] of ``count`` JointState -> Float64MultiArray round trips between two processes."""
    env = process_tools.graph_env(domain_id)
    common = ["--count", str(count), "--executor", executor_kind, "--joints", str(n_joints)]
    with process_tools.ProcessGroup(env=env) as group:
        group.start("pong", process_tools.python_module_argv("ft_bringup.bench", "--role", "pong", *common))
        ping = group.start("ping", process_tools.python_module_argv("ft_bringup.bench", "--role", "ping",
                                                                    *common))
        try:
            ping.popen.wait(timeout=timeout_s + count * 0.05)
        except Exception as exc:  # subprocess.TimeoutExpired
            raise RuntimeError(f"bare round trips: ping did not finish: {exc}") from exc
        group.stop_all()
        result = None
        for line in ping.lines:
            if line.startswith("{"):
                result = json.loads(line)
    if result is None or "wall_s" not in result:
        raise RuntimeError(f"bare round trips failed: {result or ping.tail()}")
    return float(result["wall_s"])


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``ft bench``."""
    parser.add_argument("--scenario", default=BENCH_SCENARIO, help="scenario to time (default %(default)s)")
    parser.add_argument("--domain-id", type=int, default=None, help="DDS domain (default: a free one)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="scenario override, repeatable")
    parser.add_argument("--skip", action="append", default=[],
                        choices=["separate", "composed", "composed-dds", "bare", "direct"],
                        help="leave one measurement out (repeatable)")
    parser.add_argument("--out", default=None, help="keep the runs' outputs here (default: a temp dir)")
    parser.add_argument("--repeat", type=int, default=1, metavar="N",
                        help="time every measurement N times; ratios and verdicts use the medians (default 1)")


@dataclass
class Measurement:
    """One timed run: the loop's wall time [s] (start-up excluded), steps, total wall [s] including
    start-up, and the CPU seconds of the child processes (start-up included)."""

    wall_s: float
    steps: int
    total_s: float
    cpu_s: float


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _graph_run(scenario: Scenario, out_dir: Path, domain_id: int | None, processes: str,
               intra_process: bool = True) -> tuple[int, Measurement]:
    """(exit code, measurement) of one graph run with recording."""
    from ft_bringup.graph_runner import run_graph

    cpu0, t0 = _children_cpu_s(), time.perf_counter()
    code = run_graph(scenario, out_dir, domain_id=domain_id, processes=processes, write_outputs=False,
                     intra_process=intra_process)
    total, cpu = time.perf_counter() - t0, _children_cpu_s() - cpu0
    timing_path = out_dir / "graph" / "timing.json"
    timing = json.loads(timing_path.read_text()) if timing_path.exists() else {}
    return code, Measurement(float(timing.get("loop_wall_s", float("nan"))), int(timing.get("steps", 0)),
                             total, cpu)


def run_bench(args: argparse.Namespace) -> int:
    """``ft bench``: print the wall times and their ratios; 0 if every measurement ran."""
    from ft_bringup.direct_runner import run_direct
    from ft_bringup.graph_runner import graph_domain
    from ft_scenario.scenario import load_scenario

    scenario = load_scenario(args.scenario, list(args.overrides))
    dt = float(scenario.run.dt_s)
    steps = scenario.num_steps
    n = len(scenario.robot.joint_names)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"ft bench: {args.scenario}, {steps} steps of {dt * 1e3:g} ms with recording, {n} joints; "
          f"{os.cpu_count()} CPUs, load average before: {load}", flush=True)
    if args.repeat < 1:
        print(f"ft bench: error: --repeat: expected a count >= 1, got {args.repeat}", file=sys.stderr)
        return 2
    runs: dict[str, list[float]] = {}
    code = 0
    with tempfile.TemporaryDirectory(prefix="ft_bench_") as tmp:
        root = Path(args.out) if args.out else Path(tmp)
        for i in range(args.repeat):
            tag = f" (run {i + 1}/{args.repeat})" if args.repeat > 1 else ""
            run_dir = root / f"run{i + 1}" if args.repeat > 1 else root
            for mode in ("separate", "composed", "composed-dds"):
                if mode in args.skip:
                    continue
                with graph_domain(args.domain_id) as dom:
                    rc, m = _graph_run(scenario, run_dir / mode, dom, mode.removesuffix("-dds"),
                                       intra_process=not mode.endswith("-dds"))
                if rc != 0:
                    print(f"  graph {mode}: FAILED (exit {rc}){tag}", flush=True)
                    code = 1
                    continue
                runs.setdefault(mode, []).append(m.wall_s)
                print(f"  graph {mode:12s}: {m.wall_s:7.3f} s for {m.steps} steps ({m.steps / m.wall_s:6.0f} steps/s, "
                      f"{m.wall_s / m.steps * 1e3:.3f} ms/step); with start-up {m.total_s:.1f} s, "
                      f"CPU of all processes {m.cpu_s:.1f} s{tag}", flush=True)
            if "bare" not in args.skip:
                with graph_domain(args.domain_id) as dom:
                    bare = bare_round_trips(steps, domain_id=dom, n_joints=n)
                runs.setdefault("bare", []).append(bare)
                print(f"  bare round trips: {bare:7.3f} s for {steps} ({steps / bare:6.0f}/s, "
                      f"{bare / steps * 1e3:.3f} ms each): JointState -> Float64MultiArray, two processes{tag}",
                      flush=True)
            if "direct" not in args.skip:
                direct = run_direct(scenario, run_dir / "direct")
                runs.setdefault("direct", []).append(direct)
                print(f"  direct runner (reference, one loop, same recording): {direct:7.3f} s{tag}", flush=True)
    results = {mode: statistics.median(walls) for mode, walls in runs.items()}
    if args.repeat > 1:
        for mode, walls in runs.items():
            print(f"  {mode:12s}: median {results[mode]:.3f} s of {len(walls)} "
                  f"({', '.join(f'{w:.3f}' for w in walls)})", flush=True)
    _print_verdicts(results)
    return code


def _print_verdicts(results: dict[str, float]) -> None:
    bare = results.get("bare")
    sep = results.get("separate")
    comp = results.get("composed")
    if sep is not None and bare:
        ok = sep <= 2.0 * bare and sep < 5.0
        print(f"  separate / bare = {sep / bare:.2f} (target <= 2 and < 5 s: {'met' if ok else 'NOT met'})")
    if sep is not None and comp:
        print(f"  separate / composed = {sep / comp:.2f}")
    if comp is not None:
        print(f"  composed: {comp:.3f} s (target < 1.5 s: {'met' if comp < 1.5 else 'NOT met'})")
    if comp is not None and bare:
        print(f"  composed / bare = {comp / bare:.2f}")
    if comp is not None and results.get("composed-dds"):
        print(f"  composed over DDS / composed in-process = {results['composed-dds'] / comp:.2f}")
    direct = results.get("direct")
    if direct and sep is not None and comp is not None:
        print(f"  separate / direct = {sep / direct:.2f}, composed / direct = {comp / direct:.2f}")
    sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    """Child entry of the bare benchmark: ``python -m ft_bringup.bench --role ping|pong``."""
    parser = argparse.ArgumentParser(prog="ft_bringup.bench")
    parser.add_argument("--role", choices=["ping", "pong"], required=True)
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--executor", choices=["events", "single"], default="events")
    parser.add_argument("--joints", type=int, default=3)
    parser.add_argument("--timeout", type=float, default=30.0)
    from rclpy.utilities import remove_ros_args

    args = parser.parse_args(remove_ros_args(sys.argv if argv is None else argv)[1:])
    return _role_main(args.role, args.count, args.executor, args.joints, args.timeout)


if __name__ == "__main__":
    sys.exit(main())
