"""The paper's serial case through the direct runner (real runs, real tolerances)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ft_bringup.cli import main
from ft_bringup.direct_runner import simulate
from ft_bringup.run_record import load_run
from ft_scenario.scenario import load_scenario
from ft_supervisor.planner_core import build_planner_core

NO_ERROR = ["controller.model_error.inertia=0", "controller.model_error.com=0"]


def nominal_tracking_error(dt_s: float) -> float:
    s = load_scenario("serial_nominal", [*NO_ERROR, f"run.dt_s={dt_s}"])
    arrays = simulate(s)
    planner = build_planner_core(s)
    q_nom = np.array([planner.kin.nominal(float(t))[0] for t in arrays.time_s])
    return float(np.abs(arrays.position - q_nom).max())


def test_nominal_tracking_error_is_the_discretisation_alone():
    """Zero model error: the computed torque cancels the dynamics exactly; what remains is the zero-order
    hold of one period. Below 1e-4 rad at 1 ms, and about halved (ratio 0.4 to 0.6) at 0.5 ms."""
    e1 = nominal_tracking_error(0.001)
    e2 = nominal_tracking_error(0.0005)
    assert e1 < 1e-4
    assert 0.4 < e2 / e1 < 0.6, (e1, e2)


@pytest.fixture(scope="module")
def gain1_fast(tmp_path_factory):
    """serial_paper_gain1 with a 20 ms detection latency, whose recovery completes."""
    out = tmp_path_factory.mktemp("gain1_fast")
    code = main(["run", "serial_paper_gain1", "--out", str(out), "--set", "detection.latency_s=0.02",
                 "--no-figures", "--quiet"])
    assert code == 0
    return out


@pytest.fixture(scope="module")
def gain1(tmp_path_factory):
    out = tmp_path_factory.mktemp("gain1")
    assert main(["run", "serial_paper_gain1", "--out", str(out), "--no-figures", "--quiet"]) == 0
    return out


def test_stage_times_exact_to_one_step(gain1, gain1_fast):
    s = json.loads((gain1 / "summary.json").read_text())
    assert s["stages"]["failure"] == pytest.approx(4.7, abs=1e-3)
    assert s["stages"]["detected"] == pytest.approx(4.9, abs=1e-3)
    assert s["stages"]["emergency_end"] == pytest.approx(5.0, abs=1e-3)
    f = json.loads((gain1_fast / "summary.json").read_text())["stages"]
    assert (f["failure"], f["detected"], f["emergency_end"], f["recovery_end"]) == pytest.approx(
        (4.7, 4.72, 4.82, 5.32), abs=1e-3)


def test_paper_latency_refuses_an_unreachable_recovery(gain1):
    """With 200 ms of drift phi3 swings far from its path angle; locked there, the 3-link robot cannot
    reach the failure point: the supervisor must say so and stop safely instead of chasing it."""
    s = json.loads((gain1 / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert s["stages"]["recovery_end"] is None
    assert s["ee_rms_error_after_recovery_m"] is None  # no recovery: null, never NaN
    assert s["safe_stop"] and "unreachable" in s["safe_stop"]
    assert s["success"] is False
    rec = load_run(gain1 / "run.mcap")
    after = rec.time_s > 5.01
    assert np.all(rec.velocity[after] == 0.0)  # every joint held by the safe brake
    assert np.all(np.isfinite(rec.position))


def test_locked_joint_velocity_zero_after_stage_two(gain1_fast):
    rec = load_run(gain1_fast / "run.mcap")
    phi3 = rec.scenario.robot.joint_names.index("phi3")
    after = rec.time_s >= 4.82
    assert np.all(rec.velocity[after, phi3] == 0.0)
    assert np.ptp(rec.position[after, phi3]) == 0.0
    assert np.all(rec.effort[rec.time_s > 4.7005, phi3] == 0.0)  # the failed actuator delivers nothing


def test_fast_detection_recovers_onto_the_path(gain1_fast):
    s = json.loads((gain1_fast / "summary.json").read_text())
    assert s["success"] is True
    assert s["ee_rms_error_after_recovery_m"] < 5e-3
    assert s["final_ee_error_m"] < 1e-3
    healthy = [v for k, v in s["internal_shock_nm"].items() if k != "phi3"]
    assert s["internal_shock_nm"]["phi3"] is None and all(v > 0 for v in healthy)


def test_report_from_log_equals_run_summary(gain1_fast, tmp_path):
    assert main(["report", str(gain1_fast / "run.mcap"), "--out", str(tmp_path), "--no-figures"]) == 0
    a = json.loads((gain1_fast / "summary.json").read_text())
    b = json.loads((tmp_path / "summary.json").read_text())
    assert a == b  # wall time and runner come from the log's run record


def test_rejoin_strategy_meets_the_path_on_the_original_clock(tmp_path):
    """A -> B -> C: the recovery ends on the path point of the recovery end time; no delay, 10 s run."""
    code = main(["run", "serial_paper_gain1", "--out", str(tmp_path), "--set", "detection.latency_s=0.02",
                 "--set", "recovery.strategy=rejoin", "--no-figures", "--quiet"])
    assert code == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    rec = load_run(tmp_path / "run.mcap")
    assert rec.time_s[-1] == pytest.approx(10.0)
    k_r = int(round(s["stages"]["recovery_end"] / rec.dt_s))
    assert rec.mode_field("path_time_offset_s")[k_r, 0] == pytest.approx(0.0, abs=1e-12)
    assert rec.mode_field("target_path_time_s")[k_r, 0] == pytest.approx(5.32, abs=1e-9)
    assert s["success"] is True and s["final_ee_error_m"] < 1e-3


def test_figures_of_fig5_are_drawn(gain1_fast, tmp_path):
    from ft_bringup.run_pipeline import write_run_outputs

    write_run_outputs(tmp_path, log_path=gain1_fast / "run.mcap")
    names = sorted(p.name for p in (tmp_path / "figures").glob("*.png"))
    for letter in "abcdefg":
        assert any(n.startswith(f"fig5{letter}_") for n in names), names
    assert all((tmp_path / "figures" / n).stat().st_size > 10_000 for n in names)


def test_ten_second_log_is_compact_and_opens_in_rosbags(gain1):
    """The 10 s run's log: zstd chunks, <= 5 MB, and rosbags reads as many messages per topic as our reader."""
    from collections import Counter  # noqa: PLC0415

    import mcap.reader  # noqa: PLC0415
    from rosbags.highlevel import AnyReader  # noqa: PLC0415

    from ft_bringup.bag.reader import read_messages  # noqa: PLC0415

    log = gain1 / "run.mcap"
    assert log.stat().st_size <= 5_000_000
    with open(log, "rb") as f:
        chunks = mcap.reader.make_reader(f).get_summary().chunk_indexes
    assert chunks and {c.compression for c in chunks} == {"zstd"}
    ours = Counter(m.topic for m in read_messages(log))
    with AnyReader([log]) as reader:
        theirs = Counter(conn.topic for conn, _, _ in reader.messages())
        js = next(c for c in reader.connections if c.topic == "/joint_states")
        last = None
        for conn, _, raw in reader.messages(connections=[js]):
            last = reader.deserialize(raw, conn.msgtype)
    assert theirs == ours and ours["/joint_states"] == len(load_run(log).time_s) > 10_000
    assert np.allclose(last.position, load_run(log).position[-1], rtol=0, atol=0)
