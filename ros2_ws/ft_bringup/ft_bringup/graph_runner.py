"""``ft run SCENARIO --runner graph`` and ``ft launch``: start the node graph, run it, shut it down.

Layouts (``processes``): ``separate`` (default) starts each node as its own OS process plus the
recorder process; ``composed`` starts one process holding the same five nodes on one executor.
Every child runs on one DDS domain (default: a free one from ``domain_coordinator``), with
localhost-only discovery. The runner's own monitor node (own ``Context``) listens to the readiness
reports, ``/clock`` and ``/diagnostics`` and prints progress on stderr every 0.5 s of sim time.

Sequence: write ``scenario.yaml`` and per-run parameter files (``graph/params``), start the children
(output in ``graph/logs``), wait for the simulator (or the composed process) to finish: it starts step
0 only when every node reported ready (endpoints matched) and ends the run after the last step, or
aborts it (a silent peer: exit 3; never ready: exit 4). Then SIGINT to the recorder (it drains and
closes ``run.mcap``), SIGINT to the rest (escalating to SIGTERM/SIGKILL), check every exit code and the
number of recorded steps, and write summary.json and figures/ from run.mcap (``ft_bringup.run_pipeline``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from ft_bringup import network, process_tools
from ft_msgs_py import convert
from ft_msgs_py import topics as T
from ft_node_runtime import lockstep, node_common
from ft_scenario.model import Scenario

PROCESS_MODES = ("separate", "composed")
NODE_MODULES = {
    T.SIMULATOR_NODE: "ft_sim.simulator_node",
    T.CONTROLLER_NODE: "ft_controller.controller_node",
    T.SUPERVISOR_NODE: "ft_supervisor.supervisor_node",
    T.PLANNER_NODE: "ft_supervisor.planner_node",
    T.RECORDER_NODE: "ft_bringup.recorder_node",
}
#: The console entry points (setup.py of each package); the runner starts these when installed.
NODE_ENTRY_POINTS = {
    T.SIMULATOR_NODE: "ft_simulator_node",
    T.CONTROLLER_NODE: "ft_controller_node",
    T.SUPERVISOR_NODE: "ft_supervisor_node",
    T.PLANNER_NODE: "ft_planner_node",
    T.RECORDER_NODE: "ft_recorder_node",
}
COMPOSED_NAME = "ft_composed"
PROGRESS_PERIOD_S = 0.5  # sim time between progress lines
#: wall seconds without any sim-time progress after which the runner gives up on a live simulator
STALL_TIMEOUT_S = 60.0


class GraphRunError(RuntimeError):
    """The graph run failed; the message says why (and which node)."""


def params_template(node: str) -> dict[str, Any]:
    """The shipped parameter file of ``node`` (ft_bringup/config/params/<node>.yaml) as a dict."""
    from importlib import resources

    text = resources.files("ft_bringup").joinpath(f"config/params/{node}.yaml").read_text(encoding="utf-8")
    return yaml.safe_load(text)


def write_params(directory: Path, scenario_file: Path, graph_nodes: list[str], *, mcap_path: Path | None,
                 timing_file: Path, overrides: Mapping[str, Mapping[str, Any]] | None = None
                 ) -> dict[str, Path]:
    """Per-node parameter files for one run (node -> path), plus ``all`` (every section, for composed)."""
    directory.mkdir(parents=True, exist_ok=True)
    merged: dict[str, Any] = {}
    paths: dict[str, Path] = {}
    for node in graph_nodes:
        data = params_template(node)
        params = data[node]["ros__parameters"]
        params["scenario_file"] = str(scenario_file)
        params["graph_nodes"] = list(graph_nodes)
        if node == T.RECORDER_NODE:
            if mcap_path is None:
                raise ValueError("mcap_path: the recorder needs an output file")
            params["output_path"] = str(mcap_path)
        if node == T.SIMULATOR_NODE:
            params["timing_file"] = str(timing_file)
        for key, value in (overrides or {}).get(node, {}).items():
            params[key] = value
        path = directory / f"{node}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        paths[node] = path
        merged.update(data)
    paths["all"] = directory / "all_nodes.yaml"
    paths["all"].write_text(yaml.safe_dump(merged, sort_keys=False))
    return paths


@contextlib.contextmanager
def graph_domain(domain_id: int | None) -> Iterator[int]:
    """The requested domain id, or a free one held for the duration (``domain_coordinator``)."""
    if domain_id is not None:
        if not 0 <= int(domain_id) <= 232:
            raise ValueError(f"--domain-id: expected 0..232, got {domain_id!r}")
        yield int(domain_id)
        return
    from domain_coordinator import domain_id as free_domain

    with free_domain() as dom:
        try:
            yield dom
        except OSError as exc:  # domain_coordinator would take an OSError for "port busy" and retry
            raise GraphRunError(f"graph run on domain {dom} failed: {exc}") from exc


class Monitor:
    """The runner's own rclpy node: readiness reports, sim time and stage for the progress line.

    Sim time comes from the stamps of ``/diagnostics`` (every 100 steps and on each stage change) and
    from the RUN_END event, not from ``/clock``: taking 1,000 clock messages a second cost this process
    as much CPU as a lockstep node, on a machine whose two cores the graph already fills.
    """

    def __init__(self, domain_id: int, dt_s: float, num_steps: int, label: str, pace: float = 0.0) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import String

        network.apply(os.environ, os.environ.get(network.ENV_VAR))  # before this process's first participant
        self.context = node_common.init_context([], domain_id=domain_id)
        self.node = node_common.GraphNode("ft_graph_runner", context=self.context)
        self.executor = node_common.make_executor(self.context, "events")
        self.executor.add_node(self.node)
        self.ready = node_common.ReadyListener(self.node)
        self.dt_s, self.num_steps, self.label = dt_s, num_steps, label
        self.sim_time_ns = -1
        self.stage = "NORMAL"
        self.last_progress_wall = time.monotonic()
        self._next_print_s = 0.0
        self._last_print = (time.monotonic(), 0.0)
        self._first_clock: tuple[float, float] | None = None
        from ft_bringup.rate_watch import RateWatch

        hint = "--processes composed, or a lower --rate" if "separate" in label else "a lower --rate"
        self.watch = RateWatch(dt_s, pace, hint=hint) if pace > 0 else None  # a paced run: keeping real time?
        self.node.create_subscription(DiagnosticArray, T.DIAGNOSTICS, self._on_diag, T.STATUS_QOS)
        self.node.create_subscription(String, T.EVENTS, self._on_event, T.STATUS_QOS)

    def _sim_time(self, t_ns: int) -> None:
        if t_ns > self.sim_time_ns:
            self.sim_time_ns = t_ns
            self.last_progress_wall = time.monotonic()
            if self.watch is not None:
                self.watch.update(t_ns * 1e-9, self.last_progress_wall)

    def _on_event(self, msg: Any) -> None:
        if '"RUN_END"' in msg.data:
            self._sim_time(round(self.num_steps * self.dt_s * 1e9))

    def _on_diag(self, msg: Any) -> None:
        self._sim_time(convert.stamp_ns(msg.header.stamp))
        for status in msg.status:
            for kv in status.values:
                if kv.key == "stage":
                    self.stage = kv.value

    def spin(self, duration_s: float) -> None:
        end = time.monotonic() + duration_s
        while True:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    def progress(self, out: Any = sys.stderr) -> None:
        """One line per PROGRESS_PERIOD_S of sim time: sim time, steps/s since the last line, stage."""
        t = self.sim_time_ns * 1e-9
        if self.sim_time_ns < 0 or t + 1e-12 < self._next_print_s:
            return
        now = time.monotonic()
        if self._first_clock is None:  # rates count from the first sim time seen, not from start-up
            self._first_clock = (now, t)
            self._last_print = self._first_clock
        last_wall, last_t = self._last_print
        rate = f"{(t - last_t) / self.dt_s / (now - last_wall):8.0f}" if now > last_wall else "       -"
        self._last_print = (now, t)
        self._next_print_s = (int(t / PROGRESS_PERIOD_S + 1e-9) + 1) * PROGRESS_PERIOD_S
        total = self.num_steps * self.dt_s
        if self.watch is None:
            print(f"{self.label}: t = {t:7.3f} / {total:.3f} s  {rate} steps/s  stage {self.stage}",
                  file=out, flush=True)
            return
        print(f"{self.label}: t = {t:7.3f} / {total:.3f} s  {self.watch.line()}  stage {self.stage}",
              file=out, flush=True)
        warning = self.watch.warning()
        if warning is not None:
            print(f"{self.label}: warning: {warning}", file=out, flush=True)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


def _children(processes: str, graph_nodes: list[str], params: dict[str, Path],
              composed_flags: Sequence[str] = ()) -> list[tuple[str, list[str]]]:
    if processes == "composed":
        return [(COMPOSED_NAME, process_tools.python_module_argv(
            "ft_bringup.composed", *composed_flags, "--ros-args", "--params-file", str(params["all"])))]
    order = [T.RECORDER_NODE, T.CONTROLLER_NODE, T.SUPERVISOR_NODE, T.PLANNER_NODE, T.SIMULATOR_NODE]
    return [(n, [*node_command(n), "--ros-args", "--params-file", str(params[n])]) for n in order if n in graph_nodes]


def node_command(node: str) -> list[str]:
    """The node's console entry point next to this interpreter (the venv's bin), else ``python -m``."""
    script = Path(sys.executable).parent / NODE_ENTRY_POINTS[node]
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    return process_tools.python_module_argv(NODE_MODULES[node])


def run_graph(scenario: Scenario, out_dir: str | os.PathLike, domain_id: int | None = None,
              processes: str = "separate", *, peer_timeout_s: float = 1.0, rate: float = 0.0,
              record: bool = True, hold_at_end: bool = False, write_outputs: bool = True,
              echo: Any = None, stop: node_common.StopRequest | None = None,
              on_started: Callable[[process_tools.ProcessGroup], None] | None = None,
              node_overrides: Mapping[str, Mapping[str, Any]] | None = None, intra_process: bool = True,
              read_only_records: bool = False, check_domain: bool = False) -> int:
    """Run ``scenario`` through the node graph into ``out_dir``; returns the exit code (0 = success).

    Writes out_dir/run.mcap (if ``record``), scenario.yaml, graph/ (params, logs, timing.json) and,
    with ``write_outputs`` and a successful run, summary.json and figures/ via
    ``ft_bringup.run_pipeline.write_run_outputs`` (a failed run leaves its readable log for ``ft report``).
    Errors are printed on stderr with the failing node; the code is the simulator's (3: a peer stopped
    answering, 4: the graph never became ready) or 1 (another node failed, or the log is incomplete).
    ``on_started(group)`` is called once every child is started (tests use it to inject failures);
    ``node_overrides``: node -> {parameter: value} on top of the shipped files (e.g. an outside
    observer: ``extra_subscribers`` and the simulator's ``wait_for_nodes``); ``intra_process``: with
    ``composed``, the nodes' topics in-process (``ft_node_runtime.local_bus``), else over DDS only;
    ``read_only_records``: with ``composed``, the records the nodes share are read-only (a check that
    no node changes what it published or received: it would raise); ``check_domain``: a ``domain_id``
    on which another graph's nodes are seen is refused (``domain_check``; the CLI's ``--domain-id``).
    """
    if processes not in PROCESS_MODES:
        raise ValueError(f"--processes: expected one of {PROCESS_MODES}, got {processes!r}")
    if not float(peer_timeout_s) > 0:
        raise ValueError(f"peer_timeout_s: must be > 0 s (got {peer_timeout_s!r})")
    if not float(rate) >= 0:
        raise ValueError(f"rate: must be >= 0 (0 = unpaced; got {rate!r})")
    from ft_scenario.scenario import dump_scenario

    out = Path(out_dir)
    graph_dir = out / "graph"
    out.mkdir(parents=True, exist_ok=True)
    scenario_file = out / "scenario.yaml"
    dump_scenario(scenario, scenario_file)
    graph_nodes = list(lockstep.GRAPH_NODES if record else lockstep.LOCKSTEP_NODES)
    mcap_path = out / "run.mcap"
    timing_file = graph_dir / "timing.json"
    for stale in (timing_file, mcap_path):  # never report on a previous run's files
        if stale.exists():
            stale.unlink()
    overrides = {name: dict(values) for name, values in (node_overrides or {}).items()}
    unknown = sorted(set(overrides) - set(graph_nodes))
    if unknown:
        raise ValueError(f"node_overrides: no such node in this graph: {unknown} (nodes: {graph_nodes})")
    overrides.setdefault(T.SIMULATOR_NODE, {}).update(
        {"peer_timeout_s": float(peer_timeout_s), "rate": float(rate), "hold_at_end": hold_at_end})
    params = write_params(graph_dir / "params", scenario_file, graph_nodes,
                          mcap_path=mcap_path if record else None, timing_file=timing_file, overrides=overrides)
    dt = float(scenario.run.dt_s)
    num_steps = scenario.num_steps
    label = f"graph[{processes}]"
    from ft_bringup import orphans

    orphans.clean_dead_runs()  # segments and temporary folders of runs whose processes are dead
    with graph_domain(domain_id) as dom:
        print(f"{label}: {scenario.name or 'scenario'}: {num_steps} steps, domain {dom}, "
              f"output {out}", file=sys.stderr, flush=True)
        from ft_bringup.composed import process_flags

        code, sim_rc, wall = _run_children(processes, graph_nodes, params, dom, graph_dir, dt, num_steps,
                                           label, echo, stop, on_started,
                                           process_flags(intra_process, read_only_records), pace=float(rate),
                                           forced_domain=check_domain and domain_id is not None)
    if record and mcap_path.exists():
        code = _check_log(mcap_path, num_steps, sim_rc, code)
    timing = json.loads(timing_file.read_text()) if timing_file.exists() else {}
    if write_outputs and record and code == 0 and mcap_path.exists():  # a failed run keeps only its log
        try:
            from ft_bringup.run_pipeline import write_run_outputs

            write_run_outputs(out, scenario, float(timing.get("loop_wall_s", wall)), runner="graph")
        except Exception as exc:  # noqa: BLE001 -- the log stays; say why the report failed
            print(f"{label}: error: writing summary/figures from {mcap_path} failed: "
                  f"{type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
            code = code or 1
    if code == 0:
        print(f"{label}: done: {num_steps} steps in {timing.get('loop_wall_s', wall):.3f} s (lockstep loop); "
              f"{out}", file=sys.stderr, flush=True)
    return code


def _run_children(processes: str, graph_nodes: list[str], params: dict[str, Path], dom: int, graph_dir: Path,
                  dt: float, num_steps: int, label: str, echo: Any,
                  stop: node_common.StopRequest | None,
                  on_started: Callable[[process_tools.ProcessGroup], None] | None,
                  composed_flags: Sequence[str] = (), pace: float = 0.0,
                  forced_domain: bool = False) -> tuple[int, int | None, float]:
    """Start, watch and stop the children; returns (code, simulator exit code, wall time [s])."""
    env = process_tools.graph_env(dom)
    own_stop = stop is None
    if own_stop:
        stop = node_common.StopRequest().install()
    group = process_tools.ProcessGroup(env=env, log_dir=graph_dir / "logs", echo=echo)
    monitor = None
    reported: set[str] = set()
    code, sim_rc = 0, None
    t0 = time.monotonic()
    main_name = COMPOSED_NAME if processes == "composed" else T.SIMULATOR_NODE
    try:
        monitor = Monitor(dom, dt, num_steps, label, pace)  # first, so that discovery finds it early
        if forced_domain:
            from ft_bringup.domain_check import refuse_if_in_use

            refuse_if_in_use(dom, monitor.node, monitor.spin)
        for name, argv in _children(processes, graph_nodes, params, composed_flags):
            group.start(name, argv)
        main = group.procs[main_name]
        if on_started is not None:
            on_started(group)
        announced_ready = False
        while main.running() and not stop.requested:
            monitor.spin(0.1)
            if not announced_ready and (not monitor.ready.missing(graph_nodes) or monitor.sim_time_ns >= 0):
                announced_ready = True
                print(f"{label}: all nodes ready after {time.monotonic() - t0:.1f} s: "
                      f"{', '.join(graph_nodes)}", file=sys.stderr, flush=True)
            monitor.progress()
            dead = [p for n, p in group.procs.items()
                    if n != main_name and not p.running() and n not in group.exit_codes]
            for p in dead:
                rc = group.stop(p.name)
                reported.add(p.name)
                print(f"{label}: error: {p.name} exited early with code {rc}:\n{p.tail(15)}",
                      file=sys.stderr, flush=True)
                code = 1
            if dead and not any("graph ready" in line for line in list(main.lines)):
                print(f"{label}: error: the graph cannot start without {', '.join(p.name for p in dead)}; "
                      f"stopping it", file=sys.stderr, flush=True)
                break
            if any(p.name == T.RECORDER_NODE for p in dead):  # no log: stop as for any dead peer
                print(f"{label}: error: the recorder died: stopping the graph (what it wrote is in the log; "
                      f"ft recover repairs it)", file=sys.stderr, flush=True)
                break
            at_end = monitor.sim_time_ns >= round(num_steps * dt * 1e9)
            stalled = time.monotonic() - monitor.last_progress_wall > STALL_TIMEOUT_S
            if announced_ready and not at_end and stalled:
                print(f"{label}: error: no sim-time progress for {STALL_TIMEOUT_S:g} s; stopping the graph",
                      file=sys.stderr, flush=True)
                code = 1
                break
        if stop.requested:
            print(f"{label}: interrupted: stopping the graph", file=sys.stderr, flush=True)
        if not main.running():
            sim_rc = group.stop(main_name)
        if sim_rc not in (None, 0):
            what = {node_common.EXIT_PEER_TIMEOUT: "a peer stopped answering (safe brake engaged)",
                    node_common.EXIT_STARTUP_TIMEOUT: "the graph never became ready",
                    node_common.EXIT_ERROR: "the simulator failed"}.get(sim_rc, "the simulator failed")
            print(f"{label}: error: {what}; {main_name} exited with code {sim_rc}:\n{main.tail(10)}",
                  file=sys.stderr, flush=True)
            code = sim_rc if sim_rc > 0 else 1
        monitor.spin(0.1)
        monitor.progress()
        if monitor.watch is not None and monitor.watch.windows:
            print(f"{label}: real time: {monitor.watch.line()}, worst {1e3 * monitor.watch.worst_behind_s:.0f} ms "
                  "behind", file=sys.stderr, flush=True)
    finally:
        if monitor is not None:
            monitor.close()
        codes = stop_graph(group, main_name)
        if own_stop:
            stop.restore()
    interrupted = stop.requested
    for name, rc in codes.items():
        if rc != 0 and name != main_name and name not in reported:
            print(f"{label}: error: {name} exited with code {rc} on shutdown:\n{group.procs[name].tail(10)}",
                  file=sys.stderr, flush=True)
            code = code or 1
    if interrupted and code == 0 and sim_rc is None:
        code = 130
    return code, sim_rc, time.monotonic() - t0


def stop_graph(group: process_tools.ProcessGroup, first: str = T.SIMULATOR_NODE) -> dict[str, int]:
    """Stop a graph's processes in order; returns every exit code.

    ``first`` (the simulator, or the composed process) so that no new step starts, then the other
    lockstep nodes; each waits, bounded, until the recorder acknowledged what it published (a
    reliable resend dies with its writer). The recorder last: it drains what it holds and finalizes
    the file."""
    if first in group.procs and group.procs[first].running():
        group.stop(first)
    group.stop_all(except_names=[T.RECORDER_NODE])
    if T.RECORDER_NODE in group.procs and T.RECORDER_NODE not in group.exit_codes:
        group.stop(T.RECORDER_NODE, timeout_s=40.0)  # (drain_max_s 30 s)
    return group.stop_all()


def _check_log(mcap_path: Path, num_steps: int, sim_rc: int | None, code: int) -> int:
    """A complete run must have recorded every /joint_states step 0..N; say so if not."""
    from ft_bringup.bag import read_messages

    try:
        count = sum(1 for m in read_messages(mcap_path) if m.topic == T.JOINT_STATES)
    except Exception as exc:  # noqa: BLE001
        print(f"graph: error: {mcap_path} unreadable: {type(exc).__name__}: {exc}", file=sys.stderr,
              flush=True)
        return code or 1
    if sim_rc == 0 and code == 0 and count != num_steps + 1:
        print(f"graph: error: {mcap_path} holds {count} /joint_states messages, expected {num_steps + 1}",
              file=sys.stderr, flush=True)
        return 1
    return code


# --- ft launch ------------------------------------------------------------------------------------
def add_launch_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``ft launch``."""
    parser.add_argument("scenario", help="scenario name or YAML file")
    parser.add_argument("--domain-id", type=int, default=None, help="DDS domain (default: a free one)")
    parser.add_argument("--rate", type=float, default=1.0, help="pace: R x real time (default 1)")
    parser.add_argument("--processes", choices=PROCESS_MODES, default="composed",
                        help="composed (default): all nodes in one process, which holds real time on a 2-core "
                             "machine; separate: one process per node (measured at half real time there)")
    parser.add_argument("--out", default=None,
                        help="also record run.mcap (and the report) into this directory")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="scenario override, repeatable")
    parser.add_argument("--peer-timeout", type=float, default=1.0, help="simulator peer timeout [s wall]")


def run_launch(args: argparse.Namespace) -> int:
    """``ft launch``: the graph paced at ``--rate`` x real time; after the last step it holds the final
    state (nodes up, /clock stopped) until Ctrl-C. Exit codes: ``ft_bringup.exit_codes`` (130 on Ctrl-C)."""
    import tempfile

    from ft_bringup import exit_codes, output_paths, run_budget
    from ft_scenario.scenario import load_scenario

    if not args.rate > 0:
        print(f"ft launch: error: --rate: must be > 0 (got {args.rate})", file=sys.stderr)
        return 2
    if args.out is not None:
        output_paths.check_out_dir(args.out, create=False)
    scenario = load_scenario(args.scenario, list(args.overrides))
    run_budget.check_budget(scenario, args.out or tempfile.gettempdir(), source=args.scenario,
                            record=args.out is not None)
    stop = node_common.StopRequest().install()
    try:
        with tempfile.TemporaryDirectory(prefix="ft_launch_") as tmp:
            from ft_bringup.orphans import write_owner

            write_owner(tmp)  # a later run removes it if we are killed
            out = Path(args.out) if args.out else Path(tmp)
            code = run_graph(scenario, out, args.domain_id, args.processes, peer_timeout_s=args.peer_timeout,
                             rate=args.rate, record=args.out is not None, hold_at_end=True,
                             write_outputs=args.out is not None, stop=stop, check_domain=True)
    except GraphRunError as exc:
        print(f"ft launch: error: {exc}", file=sys.stderr)
        return exit_codes.FAILED
    except ValueError as exc:
        print(f"ft launch: error: {exc}", file=sys.stderr)
        return exit_codes.USAGE
    finally:
        stop.restore()
    return exit_codes.from_graph(code)
