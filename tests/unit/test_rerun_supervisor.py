"""``ft replay LOG --rerun supervisor``: the supervisor core re-run offline on a direct-run log.

The re-run of an unchanged scenario must reproduce every logged decision bit for bit; a changed
detector setting (latency 0.2 s -> 0.1 s) must be reported with the new detection time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ft_bringup.cli import main as ft_main
from ft_bringup.direct_runner import run_direct
from ft_bringup.rerun import rerun_supervisor, run_rerun
from ft_bringup.run_record import RunLogError
from ft_scenario.scenario import ScenarioError, load_scenario

# phi3 fails at 0.2 s, detected 0.2 s later (step 400 of dt 1 ms), emergency until 0.5 s.
SHORT = ["run.duration_s=0.5", "faults.0.time_s=0.2"]


@pytest.fixture(scope="module")
def log_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rerun")
    run_direct(load_scenario("serial_paper_gain1", SHORT), out)
    return out / "run.mcap"


def test_unchanged_scenario_reproduces_every_decision(log_path: Path) -> None:
    res = rerun_supervisor(log_path)
    assert res.identical
    assert res.first_step is None and res.differing_steps == 0 and res.event_diff is None
    assert res.steps == 501
    assert [e["event"] for e in res.rerun_events][:2] == ["FAILURE_DETECTED", "BRAKE_ENGAGED"]
    (f,) = res.rerun_timeline
    assert f["joint"] == "phi3"
    assert f["failure"] == pytest.approx(0.2, abs=1e-9)
    assert f["detected"] == pytest.approx(0.4, abs=1e-9)
    assert f["emergency_end"] == pytest.approx(0.5, abs=1e-9)
    assert res.rerun_timeline == res.logged_timeline


def test_cli_exit_code_identical(log_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert ft_main(["replay", str(log_path), "--rerun", "supervisor"]) == 0
    out = capsys.readouterr().out
    assert "identical" in out and "detected 0.4000 s" in out


def test_changed_latency_is_reported_with_new_detection_time(log_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    res = rerun_supervisor(log_path, ["detection.latency_s=0.1"])
    assert not res.identical
    assert res.first_step == 300  # failure at step 200 + 100 steps latency
    assert {"stage", "failed", "brake", "detected_step"} <= set(res.fields)
    assert res.rerun_row is not None and res.logged_row is not None
    assert res.rerun_row[1] == 2.0 and res.logged_row[1] == 0.0  # EMERGENCY in the re-run, NORMAL in the log
    assert res.event_diff == 0
    assert res.rerun_events[0]["event"] == "FAILURE_DETECTED" and res.rerun_events[0]["step"] == 300
    assert res.logged_events[0]["step"] == 400
    (new,) = res.rerun_timeline
    (old,) = res.logged_timeline
    assert new["detected"] == pytest.approx(0.3, abs=1e-9) and old["detected"] == pytest.approx(0.4, abs=1e-9)
    assert new["emergency_end"] == pytest.approx(0.4, abs=1e-9)

    argv = ["replay", str(log_path), "--rerun", "supervisor", "--set", "detection.latency_s=0.1"]
    assert ft_main(argv) == 1
    out = capsys.readouterr().out
    assert "DIFFERENT: mode rows differ from step 300 on" in out
    assert "detected 0.3000 s" in out and "detected 0.4000 s" in out


def test_same_value_override_is_identical(log_path: Path) -> None:
    assert rerun_supervisor(log_path, ["detection.latency_s=0.2"]).identical


def test_bad_inputs_exit_2(log_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(RunLogError, match="no such file"):
        rerun_supervisor(tmp_path / "missing.mcap")
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not an mcap file at all" * 10)
    assert run_rerun(str(garbage)) == 2
    with pytest.raises(ScenarioError, match="detection.latency_s"):
        rerun_supervisor(log_path, ["detection.latency_s=-1"])
    assert run_rerun(str(log_path), ["detection.latency_s=-1"]) == 2
    err = capsys.readouterr().err
    assert "garbage.mcap" in err and "detection.latency_s" in err


def test_rerun_rows_match_logged_rows_exactly(log_path: Path) -> None:
    """The comparison is bit for bit: the logged rows hold NaN (target path time before a failure)."""
    from ft_bringup.run_record import load_run

    rec = load_run(log_path)
    assert np.isnan(rec.mode_field("target_path_time_s")[0, 0])
    assert rerun_supervisor(log_path).differing_steps == 0


def test_log_cut_mid_step_compares_the_complete_steps(log_path: Path, tmp_path: Path) -> None:
    """A run stopped by Ctrl-C may end after part of a step's messages: that step is left out."""
    from ft_bringup.bag import read_messages
    from ft_bringup.run_log import open_run_log
    from ft_bringup.run_record import load_run
    from ft_msgs_py import topics as T

    cut = tmp_path / "cut.mcap"
    messages = list(read_messages(log_path))
    last_mode = max(i for i, m in enumerate(messages) if m.topic == T.SUPERVISOR_MODE)
    with open_run_log(cut, load_run(log_path).scenario) as writer:
        for m in messages[:last_mode]:  # step 500: clock ... commands, no mode
            writer.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    res = rerun_supervisor(cut)
    assert res.identical and res.steps == 500 and res.logged_steps == 501
    assert res.rerun_timeline[0]["emergency_end"] is None  # the emergency ends at step 500, not compared
    assert run_rerun(str(cut)) == 0
