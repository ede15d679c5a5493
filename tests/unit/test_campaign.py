"""``ft campaign``: specs validated up front, an 8-point campaign on a 2-worker LocalCluster whose rows
equal single ``ft run``s, a failing point recorded as a row, ``--resume`` skipping done points."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from ft_bringup.campaign_point import _non_finite, flatten
from ft_bringup.campaign_report import read_results, write_report, write_results
from ft_bringup.campaign_spec import SpecError, load_campaign, override_item, point_id
from ft_bringup.cli import main
from ft_scenario.scenario import load_scenario

FIXED = ["faults=[{joint: leg2_phi2, time_s: 0.3}]", "run.duration_s=1.0", "detection.latency_s=0.02"]
# 4 base separations x 2 failing joints; a 5 m separation puts the path out of the legs' reach, which
# the scenario's validation does not know: those two points raise in the run (rows with their error)
SPEC = f"""
name: small
base: parallel_paper
set: {json.dumps(FIXED)}
axes:
  robot.base_separation_m: [0.5, 0.4, 5.0, 0.6]
  faults.0.joint: [leg1_phi2, leg2_phi2]
"""


def write_spec(tmp_path: Path, text: str, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module", autouse=True)
def _reap_dask_offload_thread() -> Iterator[None]:
    """A client of ``dask.distributed`` starts the thread of its module-wide offload executor and leaves
    it running; with it, every later direct run in this pytest process writes its log in-process
    (``log_feed.writer_process_possible``: no fork beside another thread). After this module's
    campaigns: a fresh (idle) executor in its place, the used one shut down and its thread joined."""
    yield
    import sys
    from concurrent.futures import ThreadPoolExecutor

    utils = sys.modules.get("distributed.utils")
    if utils is not None:
        used, utils._offload_executor = utils._offload_executor, ThreadPoolExecutor(
            max_workers=1, thread_name_prefix="Dask-Offload")
        used.shutdown(wait=True)


@pytest.fixture(autouse=True)
def _twin_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FT_TWIN_CACHE", str(tmp_path_factory.getbasetemp() / "twins"))


@pytest.mark.parametrize(("axes", "expected"), [
    ("faults.0.time_s: [0.3, 99.0]", "axes.faults.0.time_s: value 99.0: faults[0].time_s: must be inside the run"),
    ("controller.gainz: [I]", "axes.controller.gainz: value 'I': controller.gainz: unknown key"),
    ("faults.0.joint: [phi9]", "axes.faults.0.joint: value 'phi9': faults[0].joint: no such joint"),
    ("faults.0.time_s: {start: 1, stop: 0, step: 0.1}", "axes.faults.0.time_s: needs step > 0 and stop >= start"),
    ("faults.0.time_s: 0.3", "axes.faults.0.time_s: must be a list of values or a range"),
])
def test_a_bad_axis_is_one_line_and_exit_2_before_any_run(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                          axes: str, expected: str) -> None:
    spec = write_spec(tmp_path, f"base: serial_paper_gain1\naxes:\n  {axes}\n")
    assert main(["campaign", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(spec) in err and expected in err, err
    assert not (tmp_path / "out").exists()


def test_spec_expansion_ranges_samples_and_point_ids(tmp_path: Path) -> None:
    spec = write_spec(tmp_path, """
base: serial_paper_gain1
axes:
  faults.0.time_s: {start: 0.25, stop: 1.0, step: 0.25}
samples:
  count: 3
  seed: 7
  fields:
    controller.model_error.com: {uniform: [-0.05, 0.05]}
    sensors.seed: {integers: [0, 1000]}
""")
    c = load_campaign(str(spec))
    assert len(c.points) == 12 and c.columns == ["faults.0.time_s", "controller.model_error.com", "sensors.seed"]
    assert c.axes["faults.0.time_s"] == [0.25, 0.5, 0.75, 1.0]
    again = load_campaign(str(spec))
    assert [p.point_id for p in again.points] == [p.point_id for p in c.points]  # seeded
    p = c.points[5]
    alone = load_scenario("serial_paper_gain1", [override_item(k, v) for k, v in p.values.items()])
    assert point_id(alone) == p.point_id and alone == p.scenario  # the same filled scenario as ft run --set
    assert override_item("a.b", 1e-05) == "a.b=1.0e-05"  # a float that reads back as a float
    with pytest.raises(SpecError, match="samples.fields.x.uniform: needs lo < hi"):
        load_campaign(str(write_spec(tmp_path, "base: serial_nominal\nsamples: {count: 2, fields: {x: {uniform: "
                                                "[1, 0]}}}\n", "bad.yaml")))


def test_non_finite_runs_are_named() -> None:
    arrays = SimpleNamespace(time_s=np.arange(4) * 0.001, position=np.zeros((4, 2)), velocity=np.zeros((4, 2)),
                             effort=np.zeros((4, 2)), command=np.zeros((4, 2)), ee_pose=np.zeros((4, 3)))
    assert _non_finite(arrays) is None
    arrays.velocity[2, 1] = np.inf
    assert _non_finite(arrays) == "non-finite velocity from step 2 (t = 0.002 s)"


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("campaign")
    spec = write_spec(tmp, SPEC)
    assert main(["campaign", str(spec), "--out", str(tmp / "out"), "--workers", "2", "--quiet"]) == 0
    return spec, tmp / "out"


def _summary_columns(row: dict) -> dict:
    skip = {"index", "point", "status", "error", "point_s", "point_cpu_s", "wall_time_s", "robot.base_separation_m",
            "faults.0.joint"}
    return {k: v for k, v in row.items() if k not in skip}


def test_rows_equal_single_runs_and_a_failing_point_is_a_row(small: tuple[Path, Path], tmp_path: Path) -> None:
    spec, out = small
    rows = read_results(out / "results.parquet")
    assert [r["index"] for r in rows] == list(range(8))
    assert [r["status"] for r in rows] == ["ok"] * 4 + ["error"] * 2 + ["ok"] * 2
    campaign = load_campaign(str(spec))
    for row, point in zip(rows, campaign.points, strict=True):
        assert row["point"] == point.point_id
        sets = [x for item in [*FIXED, *(override_item(k, v) for k, v in point.values.items())]
                for x in ("--set", item)]
        code = main(["run", "parallel_paper", *sets, "--out", str(tmp_path / str(point.index)), "--no-figures",
                     "--quiet"])
        if row["status"] == "error":
            assert code == 2  # the same run alone stops with its error
            assert "out of reach of the leg based at (5, 0)" in row["error"]
            assert row["peak_ee_deviation_m"] is None
            continue
        assert code == 0
        alone = flatten(json.loads((tmp_path / str(point.index) / "summary.json").read_text()))
        assert _summary_columns(row) == {k: v for k, v in alone.items() if k != "wall_time_s"}
    assert any(r["stages.recovery_end"] is not None for r in rows)  # some recover within the second
    report = (out / "campaign.md").read_text()
    assert "status: error 2, ok 6" in report and "runs/hour" in report


def test_resume_skips_done_points(small: tuple[Path, Path], capsys: pytest.CaptureFixture) -> None:
    spec, out = small
    rows = read_results(out / "results.parquet")
    capsys.readouterr()
    assert main(["campaign", str(spec), "--out", str(out), "--resume", "--quiet"]) == 0
    assert "8 points, 0 to run" in capsys.readouterr().err
    assert read_results(out / "results.parquet") == rows
    write_results(rows[:6], out / "results.parquet")  # as if stopped after six rows
    assert main(["campaign", str(spec), "--out", str(out), "--resume", "--workers", "2", "--quiet"]) == 0
    assert "8 points, 2 to run" in capsys.readouterr().err
    again = read_results(out / "results.parquet")
    assert [r["point"] for r in again] == [r["point"] for r in rows]
    assert [_summary_columns(r) for r in again] == [_summary_columns(r) for r in rows]
    assert main(["campaign", str(spec), "--out", str(out)]) == 2  # results exist and no --resume


def test_heatmaps_over_joint_and_onset(tmp_path: Path) -> None:
    axes = {"faults.0.joint": ["phi1", "phi2"], "faults.0.time_s": [0.5, 1.0, 1.5], "detection.latency_s": [0.02, 0.2]}
    rows = []
    for i, (j, t, lat) in enumerate((j, t, lat) for j in axes["faults.0.joint"] for t in axes["faults.0.time_s"]
                                    for lat in axes["detection.latency_s"]):
        rows.append({"index": i, "faults.0.joint": j, "faults.0.time_s": t, "detection.latency_s": lat,
                     "status": "ok", "success": lat < 0.1, "peak_ee_deviation_m": 0.01 * (i + 1),
                     "stages.failure": t, "stages.detected": t + lat})
    campaign = SimpleNamespace(name="synthetic", description="", path=tmp_path / "s.yaml", base="b", axes=axes,
                               sample_fields=[], columns=list(axes), points=rows)
    paths = write_report(campaign, rows, tmp_path, {})
    assert sorted(p.name for p in paths) == ["detection_latency.png", "peak_deviation_map.png", "success_map.png"]
    text = (tmp_path / "campaign.md").read_text()
    assert "### detection.latency_s=0.02" in text and "| 0.5 | ok | ok |" in text
    assert "### detection.latency_s=0.2" in text and "| 1.5 | -- | -- |" in text


def test_ctrl_c_keeps_every_finished_row(tmp_path: Path) -> None:
    """SIGINT to the whole process group (as a terminal's Ctrl-C: client, scheduler, nannies and workers)
    after some runs: exit 130, and results.parquet holds at least the runs the progress line counted."""
    import os  # noqa: PLC0415
    import re  # noqa: PLC0415
    import signal  # noqa: PLC0415
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415
    import time  # noqa: PLC0415

    spec = write_spec(tmp_path, "base: serial_paper_gain1\nset: [run.duration_s=0.3, faults.0.time_s=0.1]\n"
                                "axes:\n  faults.0.time_s: {start: 0.01, stop: 0.25, step: 0.01}\n"
                                "  faults.0.joint: [phi1, phi2, phi3, phi4]\n")
    ft = str(Path(sys.executable).with_name("ft"))
    proc = subprocess.Popen([ft, "campaign", str(spec), "--out", str(tmp_path / "out"), "--workers", "2"],
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    done, t0 = 0, time.monotonic()
    try:
        for line in proc.stderr:
            m = re.search(r"\] (\d+)/100 runs", line)
            if m:
                done = int(m.group(1))
            if done >= 10 or time.monotonic() - t0 > 120:
                break
        os.killpg(proc.pid, signal.SIGINT)
        rest = proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, rest
    assert "finished rows kept" in rest
    rows = read_results(tmp_path / "out" / "results.parquet")
    assert 10 <= done <= len(rows) < 100
    assert all(r["status"] == "ok" for r in rows)


def test_an_existing_cluster_by_address(tmp_path: Path) -> None:
    from dask.distributed import LocalCluster  # noqa: PLC0415

    spec = write_spec(tmp_path, "base: serial_paper_gain1\nset: [run.duration_s=0.3, faults.0.time_s=0.1]\n"
                                "axes:\n  faults.0.joint: [phi1, phi4]\n")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        assert main(["campaign", str(spec), "--out", str(tmp_path / "out"), "--scheduler", cluster.scheduler_address,
                     "--quiet", "--no-figures"]) == 0
    rows = read_results(tmp_path / "out" / "results.parquet")
    assert [(r["faults.0.joint"], r["status"]) for r in rows] == [("phi1", "ok"), ("phi4", "ok")]
    assert main(["campaign", str(spec), "--out", str(tmp_path / "b"), "--scheduler", "tcp://127.0.0.1:1",
                 "--workers", "2"]) == 2  # --workers belongs to a LocalCluster


def test_results_with_mixed_value_types_are_saved(tmp_path: Path) -> None:
    rows = [{"index": 1, "x": 0.5, "y": "a"}, {"index": 0, "x": 1, "y": 2, "z": None}]
    write_results(rows, tmp_path / "r.parquet")
    assert read_results(tmp_path / "r.parquet") == [{"index": 0, "x": 1.0, "y": "2", "z": None},
                                                    {"index": 1, "x": 0.5, "y": "a", "z": None}]


def test_cpu_rate_is_the_runs_an_hour_of_the_worker_cores_at_the_mean_cpu_per_run() -> None:
    from ft_bringup.campaign import cpu_rate

    rows = [{"point_cpu_s": 0.5}, {"point_cpu_s": 1.0}, {"point_cpu_s": None}, {}]
    out = cpu_rate(rows, 2)
    assert out["cpu_runs_per_hour"] == pytest.approx(3600.0 * 2 / 0.75)
    assert out["cpu"].startswith("0.750 s of worker CPU per run (mean of 2, median 0.750 s;")
    assert "9,600 runs/hour on 2 unshared cores" in out["cpu"]
    assert cpu_rate([{"point_cpu_s": None}], 2) == {}


def test_the_campaign_report_gives_the_cpu_per_run(small: tuple[Path, Path]) -> None:
    _, out = small
    rows = read_results(out / "results.parquet")
    assert all(r["point_cpu_s"] > 0.0 for r in rows if r["status"] == "ok")
    assert "- cpu: " in (out / "campaign.md").read_text()
