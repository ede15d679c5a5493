"""A run's log carries what its summary needs beyond its messages (``summary_inputs``): ``ft report``
of a new log runs no simulation and builds no planner, and gives the run's summary; an old log
without them (or with inputs that do not match its messages) has them recomputed, said in one line."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from ft_bringup import direct_runner, summary_inputs, twin_cache
from ft_bringup.bag.fast_scan import scan_payloads
from ft_bringup.cli import main
from ft_bringup.run_record import load_run
from ft_bringup.summary import compute_summary, summary_inputs_of

# a serial failure detected in 20 ms and recovered; the five-bar's two failures, both shortened
SERIAL = ["detection.latency_s=0.02", "run.duration_s=6.0"]
PARALLEL = ["faults.0.time_s=0.5", "faults.1.time_s=1.5", "run.duration_s=2.5"]


@pytest.fixture(autouse=True)
def _twin_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FT_TWIN_CACHE", str(tmp_path / "twins"))
    twin_cache.clear_memory()


def _run(tmp_path: Path, name: str, sets: list[str], out: str = "run") -> Path:
    args = [x for s in sets for x in ("--set", s)]
    assert main(["run", name, *args, "--out", str(tmp_path / out), "--no-figures", "--quiet"]) == 0
    return tmp_path / out


def _no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Neither the fault-free twin nor the planner's path may be computed from here on."""
    def refuse(*_a: object, **_k: object) -> None:
        raise AssertionError("the report computed what the log should carry")

    twin_cache.clear_memory()
    monkeypatch.setattr(twin_cache, "twin_effort", refuse)
    monkeypatch.setattr(summary_inputs, "path_poses", refuse)
    monkeypatch.setattr(direct_runner, "simulate", refuse)


@pytest.mark.parametrize(("name", "sets"), [("serial_paper_gain1", SERIAL), ("parallel_paper", PARALLEL)])
def test_ft_report_of_a_new_log_needs_no_simulation(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str], name: str,
                                                    sets: list[str]) -> None:
    run = _run(tmp_path, name, sets)
    logged = load_run(run / "run.mcap").summary_inputs
    assert logged is not None and logged.twin_rows == (6001 if name.startswith("serial") else 2501)
    assert logged.twin_steps.size > 10 and logged.path_time_s.size > 500
    capsys.readouterr()
    _no_simulation(monkeypatch)
    assert main(["report", str(run / "run.mcap"), "--out", str(tmp_path / "again"), "--no-figures"]) == 0
    assert "recomputed" not in capsys.readouterr().err
    ran = json.loads((run / "summary.json").read_text())
    assert json.loads((tmp_path / "again" / "summary.json").read_text()) == ran
    assert ran["failures"] and all(v is not None for j, v in ran["internal_shock_nm"].items()
                                   if j not in {f["joint"] for f in ran["failures"]})


def test_logged_inputs_equal_the_computed_ones(tmp_path: Path) -> None:
    run = _run(tmp_path, "parallel_paper", PARALLEL)
    rec = load_run(run / "run.mcap")
    logged = rec.summary_inputs
    rec.summary_inputs = None
    computed = summary_inputs_of(rec)
    for field in ("path_time_s", "path_pose", "twin_steps", "twin_effort"):
        assert np.array_equal(getattr(logged, field), getattr(computed, field)), field
    assert logged.twin_rows == computed.twin_rows
    assert compute_summary(load_run(run / "run.mcap")) == compute_summary(rec)


def test_an_old_log_is_recomputed_and_says_so(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    new = _run(tmp_path, "serial_paper_gain1", SERIAL, "new")
    monkeypatch.setattr(direct_runner, "log_summary_inputs", lambda *_a: None)  # a log as written before
    old = _run(tmp_path, "serial_paper_gain1", SERIAL, "old")
    assert load_run(old / "run.mcap").summary_inputs is None
    capsys.readouterr()
    assert main(["report", str(old / "run.mcap"), "--out", str(tmp_path / "again"), "--no-figures"]) == 0
    lines = [x for x in capsys.readouterr().err.splitlines() if "recomputed" in x]
    assert lines == [f"{old / 'run.mcap'}: the summary's inputs: the log carries none: the reference path and "
                     "the fault-free twin (a simulation) recomputed from its scenario"]
    ran = json.loads((new / "summary.json").read_text())
    again = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert {k: v for k, v in again.items() if k != "wall_time_s"} == {k: v for k, v in ran.items()
                                                                      if k != "wall_time_s"}


def test_inputs_that_do_not_match_the_messages_are_not_used(tmp_path: Path) -> None:
    run = _run(tmp_path, "serial_paper_gain1", SERIAL)
    rec = load_run(run / "run.mcap")
    good = compute_summary(load_run(run / "run.mcap"))
    logged = rec.summary_inputs
    assert logged.for_scenario(rec.scenario)
    key = logged.scenario_sha256
    rec.summary_inputs = summary_inputs.SummaryInputs(logged.path_time_s[1:], logged.path_pose[1:] + 1.0,
                                                      logged.twin_rows, logged.twin_steps, logged.twin_effort, key)
    assert compute_summary(rec) == good and rec.summary_inputs.path_time_s.size == logged.path_time_s.size
    rec.summary_inputs = summary_inputs.SummaryInputs(logged.path_time_s, logged.path_pose, logged.twin_rows,
                                                      logged.twin_steps[:-1], logged.twin_effort[:-1] + 5.0, key)
    assert compute_summary(rec) == good and rec.summary_inputs.twin_steps.size == logged.twin_steps.size
    # the same times and steps, made for another scenario (e.g. an edited embedded scenario)
    rec.summary_inputs = summary_inputs.SummaryInputs(logged.path_time_s, logged.path_pose + 1.0, logged.twin_rows,
                                                      logged.twin_steps, logged.twin_effort + 5.0, "other")
    assert compute_summary(rec) == good and rec.summary_inputs.scenario_sha256 == key


def test_a_run_without_failure_logs_the_path_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run = _run(tmp_path, "serial_nominal", ["run.duration_s=1.0"])
    logged = load_run(run / "run.mcap").summary_inputs
    assert logged.twin_rows == 0 and logged.twin_steps.size == 0 and logged.twin_effort.shape == (0, 4)
    _no_simulation(monkeypatch)
    assert compute_summary(load_run(run / "run.mcap")) == {**json.loads((run / "summary.json").read_text()),
                                                           "wall_time_s": None}


def test_the_attachment_is_a_plain_mcap_attachment(tmp_path: Path) -> None:
    run = _run(tmp_path, "serial_nominal", ["run.duration_s=0.5"])
    with open(run / "run.mcap", "rb") as fh:
        found = [(a.name, a.media_type, a.data) for a in make_reader(fh).iter_attachments()]
    assert [(n, m) for n, m, _ in found] == [(summary_inputs.ATTACHMENT_NAME, summary_inputs.MEDIA_TYPE)]
    assert scan_payloads(run / "run.mcap").attachments == {summary_inputs.ATTACHMENT_NAME: found[0][2]}
    with np.load(io.BytesIO(found[0][2]), allow_pickle=False) as z:  # an .npz any numpy reads
        assert z["path_pose"].shape == (501, 3)
    data = bytearray((run / "run.mcap").read_bytes())
    at = data.index(found[0][2])
    data[at + 40] ^= 0xFF  # inside the attachment's data: its CRC no longer matches
    (tmp_path / "bad.mcap").write_bytes(bytes(data))
    scanned = scan_payloads(tmp_path / "bad.mcap")
    assert scanned.truncated and "CRC" in scanned.error


def test_inputs_round_trip_and_refuse_other_content() -> None:
    inputs = summary_inputs.SummaryInputs(np.array([0.0, 0.5]), np.arange(6.0).reshape(2, 3), 10,
                                          np.array([3, 4]), np.ones((2, 4)), "ab12")
    back = summary_inputs.SummaryInputs.from_bytes(inputs.to_bytes())
    assert back.twin_rows == 10 and np.array_equal(back.path_pose, inputs.path_pose)
    assert back.scenario_sha256 == "ab12"
    assert np.array_equal(back.reference_path(np.array([0.5, 0.0, 0.5])), inputs.path_pose[[1, 0, 1]])
    assert back.reference_path(np.array([0.25])) is None
    assert back.twin_effort_at(np.array([3])) is None and back.twin_effort_at(np.array([3, 4])).shape == (2, 4)
    for bad in (b"", b"not an npz", inputs.to_bytes()[:-20]):
        with pytest.raises(ValueError):
            summary_inputs.SummaryInputs.from_bytes(bad)
        assert summary_inputs.from_attachment(bad) is None
    wrong = summary_inputs.SummaryInputs(np.array([0.0]), np.zeros((2, 3)), 1, np.array([0]), np.zeros((1, 4)))
    with pytest.raises(ValueError, match="shape"):
        summary_inputs.SummaryInputs.from_bytes(wrong.to_bytes())


def test_planned_poses_take_the_last_row_of_each_path_time() -> None:
    """``planned_poses`` and ``path_poses`` as the path-time dict they replace: of the rows with a path
    time (finite time and pose), the last one's pose for each time (0.0 and -0.0 one time), the
    planner.s path for a time no row has."""
    from types import SimpleNamespace  # noqa: PLC0415

    from ft_msgs_py.layouts import desired_layout  # noqa: PLC0415
    from ft_scenario.scenario import load_scenario  # noqa: PLC0415
    from ft_supervisor.planner_core import build_planner_core  # noqa: PLC0415

    rng = np.random.default_rng(11)
    times = np.array([0.5, 0.1, -0.0, 0.5, np.nan, 0.0, 0.1, 0.3, 0.3])
    poses = rng.normal(size=(times.size, 3))
    poses[7, 1] = np.nan  # no pose: not a planned row
    fields = desired_layout(4).slices()
    rows = np.zeros((times.size, desired_layout(4).size))
    rows[:, fields["path_time_s"]] = times[:, None]
    rows[:, fields["ee_pose"]] = poses
    rec = SimpleNamespace(desired=rows, desired_field=lambda name: rows[:, fields[name]])
    want: dict[float, np.ndarray] = {}
    for t, p in zip(times.tolist(), poses, strict=True):
        if np.isfinite(t) and np.isfinite(p).all():
            want[t] = p
    planned = summary_inputs.planned_poses(rec)
    scenario = load_scenario("serial_nominal")
    ask = np.array([0.0, 0.1, 0.3, 0.5, 0.7])
    got = summary_inputs.path_poses(scenario, ask, planned)
    planner = build_planner_core(scenario)
    for i, t in enumerate(ask.tolist()):
        expect = want[t] if t in want else planner.path(t)[0]
        assert np.array_equal(got[i], expect, equal_nan=True), t
