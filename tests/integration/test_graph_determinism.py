"""``ft run S --runner graph`` twice (separate processes, then composed) and ``--runner direct`` once
give the same /joint_states positions at every step (to 1e-12 rad), and the same run outputs."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ft_bringup import graph_runner, summary_inputs, twin_cache
from ft_bringup.bag import decode, read_messages
from ft_bringup.direct_runner import run_direct
from ft_bringup.run_pipeline import write_run_outputs
from ft_bringup.run_record import load_run
from ft_bringup.summary import compute_summary
from ft_msgs_py import topics as T
from ft_msgs_py.convert import stamp_ns
from ft_node_runtime import lockstep

pytestmark = pytest.mark.graph


def positions(mcap: Path, dt_ns: int) -> dict[int, np.ndarray]:
    out: dict[int, np.ndarray] = {}
    for m in read_messages(mcap, [T.JOINT_STATES]):
        msg = decode(m.type_name, m.data)
        step, rem = divmod(stamp_ns(msg.header.stamp), dt_ns)
        assert rem == 0 and step not in out
        out[step] = np.asarray(msg.position)
    return out


def markers(mcap: Path) -> dict[int, list[tuple[str, str, int, np.ndarray]]]:
    """/ft/arm_markers by header stamp (the graph's recorder logs a message at its own sim clock, which
    may be later): (namespace, text, action, points) of every marker."""
    out = {}
    for m in read_messages(mcap, [T.ARM_MARKERS]):
        msg = decode(m.type_name, m.data)
        stamp = stamp_ns(msg.markers[0].header.stamp)
        assert stamp not in out and m.log_time_ns >= stamp
        out[stamp] = [(x.ns, x.text, x.action, np.array([[p.x, p.y, p.z] for p in x.points]).reshape(-1, 3))
                              for x in msg.markers]
    return out


def test_graph_layouts_and_direct_runner_agree(graph_api: Any, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """Through a failure and its recovery. The composed run shares its records read-only, so it also
    checks that no node changes what it published or what it received (that would raise). Each
    layout's recorder logs what the summary needs beyond the messages (``summary_inputs``)."""
    scenario = graph_api.load(graph_api.FAILURE_SCENARIO, graph_api.SHORT_FAILURE)
    dt_ns = round(scenario.run.dt_s * 1e9)
    steps = round(scenario.run.duration_s / scenario.run.dt_s)
    runs, views = {}, {}
    for mode in ("separate", "composed"):
        rc = graph_runner.run_graph(scenario, tmp_path / mode, processes=mode, write_outputs=False,
                                    peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S,
                                    read_only_records=mode == "composed")
        assert rc == 0, mode
        runs[mode] = positions(tmp_path / mode / "run.mcap", dt_ns)
        views[mode] = markers(tmp_path / mode / "run.mcap")
    run_direct(scenario, tmp_path / "direct")
    runs["direct"] = positions(tmp_path / "direct" / "run.mcap", dt_ns)
    views["direct"] = markers(tmp_path / "direct" / "run.mcap")
    for name, run in runs.items():
        assert sorted(run) == list(range(steps + 1)), name
    for name in ("separate", "composed"):
        worst = max(float(np.max(np.abs(runs[name][k] - runs["direct"][k]))) for k in runs["direct"])
        assert worst <= 1e-12, (name, worst)
        # the arm's markers: the same frames, texts and geometry (the simulator node and the direct
        # runner call the same ft_sim.arm_view)
        assert sorted(views[name]) == sorted(views["direct"]) and len(views[name]) > 30, name
        for t, frame in views["direct"].items():
            for (ns, text, action, pts), (ns2, text2, action2, pts2) in zip(frame, views[name][t], strict=True):
                assert (ns, text, action) == (ns2, text2, action2), (name, t)
                assert pts.shape == pts2.shape and np.allclose(pts, pts2, rtol=0, atol=1e-12), (name, t, ns)
    # the run moved: the comparison is not between two frozen arms
    assert float(np.max(np.abs(runs["direct"][steps] - runs["direct"][0]))) > 0.1
    # the summary of a graph log from the inputs its recorder logged equals the one computed anew, and
    # it needs neither the fault-free twin's simulation nor the planner
    fresh = {}
    for mode in ("separate", "composed"):
        rec = load_run(tmp_path / mode / "run.mcap")
        assert rec.summary_inputs is not None and rec.summary_inputs.twin_rows == steps + 1, mode
        rec.summary_inputs = None
        fresh[mode] = compute_summary(rec, 1.0)
        assert fresh[mode]["failures"], mode

    def refuse(*_a: object) -> None:
        raise AssertionError("computed what the log should carry")

    monkeypatch.setattr(twin_cache, "twin_effort", refuse)
    monkeypatch.setattr(summary_inputs, "path_poses", refuse)
    for mode in ("separate", "composed"):
        assert compute_summary(load_run(tmp_path / mode / "run.mcap"), 1.0) == fresh[mode], mode


def test_composed_graph_is_on_real_topics_and_writes_the_outputs(graph_api: Any, tmp_path: Path,
                                                                  domain_id: int) -> None:
    """An outside node joins the one-process layout; the run writes what the direct runner writes."""
    scenario = graph_api.load("serial_nominal", ["run.duration_s=0.3"])
    observer = graph_api.Observer(domain_id)
    done = threading.Event()
    spinner = threading.Thread(target=lambda: observer.spin_until(done.is_set, 300.0), daemon=True)
    spinner.start()
    overrides = {n: {"extra_subscribers": 1} for n in lockstep.GRAPH_NODES if n != T.RECORDER_NODE}
    overrides[T.SIMULATOR_NODE]["wait_for_nodes"] = [graph_api.OBSERVER]
    try:
        rc = graph_runner.run_graph(scenario, tmp_path / "g", domain_id=domain_id, processes="composed",
                                    peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S, node_overrides=overrides)
    finally:
        done.set()
        spinner.join(timeout=10.0)
        observer.close()
    assert rc == 0
    for name in ("run.mcap", "scenario.yaml", "summary.json"):
        assert (tmp_path / "g" / name).is_file(), name
    assert (tmp_path / "g" / "figures").is_dir()
    recorded = [m.data for m in read_messages(tmp_path / "g" / "run.mcap", [T.JOINT_STATES])]
    assert len(recorded) == 301
    assert observer.messages[T.JOINT_STATES] == recorded
    # ft report rebuilds the same summary from the log alone (runner and wall time from its RUN_END event)
    rebuilt = write_run_outputs(tmp_path / "again", figures=False, log_path=tmp_path / "g" / "run.mcap")
    assert rebuilt == json.loads((tmp_path / "g" / "summary.json").read_text())
    assert rebuilt["runner"] == "graph" and rebuilt["wall_time_s"] is not None


def test_graph_and_direct_agree_with_sensor_noise(graph_api: Any, tmp_path: Path) -> None:
    """The sensor model draws noise once per sample: both runners must take exactly one sample per
    step (sample 0 serves the planner's desired 0 and step 0), else their noise streams part."""
    scenario = graph_api.load("serial_nominal", ["run.duration_s=0.2", "sensors.position_noise_std_rad=0.0001",
                                                 "sensors.velocity_noise_std_rad_s=0.001"])
    dt_ns = round(scenario.run.dt_s * 1e9)
    rc = graph_runner.run_graph(scenario, tmp_path / "graph", processes="composed", write_outputs=False,
                                peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S)
    assert rc == 0
    run_direct(scenario, tmp_path / "direct")
    graph = positions(tmp_path / "graph" / "run.mcap", dt_ns)
    direct = positions(tmp_path / "direct" / "run.mcap", dt_ns)
    assert sorted(graph) == sorted(direct)
    worst = max(float(np.max(np.abs(graph[k] - direct[k]))) for k in direct)
    assert worst <= 1e-12, worst


def residual_rows(mcap: Path) -> dict[int, np.ndarray]:
    out: dict[int, np.ndarray] = {}
    for m in read_messages(mcap, [T.RESIDUALS]):
        row = np.asarray(decode(m.type_name, m.data).data)
        out[int(row[0])] = row
    return out


# the five-bar cases run the online parameter fit (detection.parameter_fit: auto) through the isolation;
# the ramp test is on (detection.ramp_test: always, the default)
MOMENTUM_CASES = {
    "serial_observer_gain1": ("serial_observer_gain1", [], "phi3", "full"),
    "parallel_observer": ("parallel_observer",
                          ["faults=[{joint: leg2_phi2, time_s: 0.94, kind: partial, effectiveness: 0.5}]",
                           "controller.model_error.inertia=0.1", "controller.model_error.com=0.05"],
                          "leg2_phi2", "partial"),
    "parallel_observer_encoder": ("parallel_observer",
                                  ["faults=[{joint: leg2_phi1, time_s: 0.94, kind: full}]",
                                   "sensors.position_quantum_rad=6.0e-6", "sensors.velocity_noise_std_rad_s=0.001"],
                                  "leg2_phi1", "full"),
}


@pytest.mark.parametrize("case", sorted(MOMENTUM_CASES))
def test_momentum_detector_in_both_layouts_and_the_direct_runner(graph_api: Any, tmp_path: Path, case: str) -> None:
    """``detection.method: momentum``: the node graph detects the failure from what the supervisor
    measures (it does not subscribe to /ft/fault_truth), and both layouts give the direct runner's
    positions and residuals to 1e-12, the same detection (joint, onset, effectiveness estimate) and the
    same events at the same steps. serial_observer_gain1 is strategy track: stage II ends when the
    brake holds (measured), decided by the supervisor and the planner each from the same samples."""
    from ft_bringup.detection_scores import score  # noqa: PLC0415
    from ft_bringup.run_record import load_run  # noqa: PLC0415

    name, extra, joint, kind = MOMENTUM_CASES[case]
    sets = [x for x in graph_api.SHORT_FAILURE if not x.startswith("detection.")]
    if extra:
        sets = [x for x in sets if not x.startswith("faults.")] + extra
    # cut at 1.3 s: the detection (<= 0.99 s), the recovery (until <= 1.07 s) and the five-bar's refined
    # estimate (1.16 s) are in the run; the rest of the 2 s path adds nothing new (FT_GRAPH_LONG=1: all)
    sets += [] if graph_api.LONG else ["run.duration_s=1.3"]
    scenario = graph_api.load(name, sets)
    dt_ns = round(scenario.run.dt_s * 1e9)
    runs, residuals, found, events = {}, {}, {}, {}
    for mode in ("separate", "composed", "direct"):
        if mode == "direct":
            run_direct(scenario, tmp_path / mode)
        else:
            rc = graph_runner.run_graph(scenario, tmp_path / mode, processes=mode, write_outputs=False,
                                        peer_timeout_s=graph_api.RELAXED_PEER_TIMEOUT_S)
            assert rc == 0, mode
        runs[mode] = positions(tmp_path / mode / "run.mcap", dt_ns)
        residuals[mode] = residual_rows(tmp_path / mode / "run.mcap")
        logged = load_run(tmp_path / mode / "run.mcap").events
        found[mode] = score(scenario, logged)["true_failures"]
        events[mode] = [(e["event"], e["step"]) for e in logged
                        if e.get("source") != "simulator" and e["event"] != "RUN_END"]
    (failure,) = found["direct"]
    if scenario.recovery.strategy == "track":
        steps = dict(events["direct"])
        assert "SAFE_STOP" not in steps and steps["EMERGENCY_END"] - steps["FAILURE_DETECTED"] <= 10
        assert steps["RECOVERY_START"] == steps["EMERGENCY_END"]
    assert failure["isolated_joint"] == joint and failure["detected_kind"] == kind
    if kind == "full":
        assert 0 < failure["detection_latency_s"] <= 0.01
    else:
        assert 0 < failure["detection_latency_s"] <= 0.05 and abs(failure["effectiveness_estimated"] - 0.5) <= 0.05
    steps = sorted(runs["direct"])
    for mode in ("separate", "composed"):
        assert sorted(runs[mode]) == steps and sorted(residuals[mode]) == steps, mode
        worst = max(float(np.max(np.abs(runs[mode][k] - runs["direct"][k]))) for k in steps)
        worst_r = max(float(np.max(np.abs(residuals[mode][k] - residuals["direct"][k]))) for k in steps)
        assert worst <= 1e-12 and worst_r <= 1e-12, (mode, worst, worst_r)
        assert found[mode] == found["direct"], mode
        assert events[mode] == events["direct"], mode
