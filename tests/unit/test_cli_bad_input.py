"""Every bad input is one line and exit 2, checked before any work (issue 14, items 4 and 5); the exit
code table (item 9) for the direct runner. The CLI is called in-process (``ft_bringup.cli.main``)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from ft_bringup import cli, exit_codes
from ft_scenario.scenario import load_scenario

SHORT = ["--set", "run.duration_s=0.2", "--no-figures", "--quiet"]


def ft(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = cli.main(list(argv))
    err = capsys.readouterr().err
    return code, err


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("runner", ["direct", "graph"])
def test_out_that_is_a_file_or_under_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str], runner: str) -> None:
    f = tmp_path / "afile"
    f.write_text("x")
    for out, what in ((f, "is not a directory"), (f / "sub", "is not a directory")):
        code, err = ft(capsys, "run", "serial_nominal", "--runner", runner, "--out", str(out), *SHORT)
        assert code == exit_codes.USAGE and what in one_line(err) and str(out) in err
    assert f.read_text() == "x"


def test_out_that_cannot_be_created(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = ft(capsys, "run", "serial_nominal", "--out", "/proc/ft_no/such", *SHORT)
    assert code == exit_codes.USAGE and "/proc/ft_no/such" in one_line(err)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_out_that_is_not_writable(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    code, err = ft(capsys, "run", "serial_nominal", "--out", str(ro / "x"), *SHORT)
    assert code == exit_codes.USAGE and "not writable" in one_line(err)


def test_report_and_paper_and_recover_check_their_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "afile"
    f.write_text("x")
    assert ft(capsys, "run", "paper", "--out", str(f), "--no-figures")[0] == exit_codes.USAGE
    assert ft(capsys, "report", str(f), "--out", str(f / "x"))[0] == exit_codes.USAGE
    code, err = ft(capsys, "recover", str(f), "-o", str(tmp_path))
    assert code == exit_codes.USAGE and "is a directory" in one_line(err)


def test_scenario_name_cannot_escape_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    (work / "esc.yaml").write_text('name: "../../escape"\n')
    code, err = ft(capsys, "run", "esc.yaml", *SHORT)
    assert code == exit_codes.USAGE and "../../escape" in one_line(err)
    assert not (tmp_path / "escape").exists() and not (work / "runs").exists()


@pytest.mark.parametrize("content, what", [
    ("", "empty"), ("# only a comment\n", "empty"), ("{}\n", "empty"), ("- a\n- b\n", "must be a mapping"),
    ("just a string\n", "must be a mapping"),
])
def test_empty_and_non_mapping_files(tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str,
                                     what: str) -> None:
    p = tmp_path / "s.yaml"
    p.write_text(content)
    code, err = ft(capsys, "run", str(p), *SHORT)
    line = one_line(err)
    assert code == exit_codes.USAGE and str(p) in line and what in line


@pytest.mark.parametrize("data", [b"\x00\x01\x02binary", b"\xff\xfe\xfdname: x\n", bytes(range(256))])
def test_binary_files_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str], data: bytes) -> None:
    p = tmp_path / "b.yaml"
    p.write_bytes(data)
    code, err = ft(capsys, "run", str(p), *SHORT)
    assert code == exit_codes.USAGE and str(p) in one_line(err)


def test_yaml_float_notations_are_numbers(tmp_path: Path) -> None:
    p = tmp_path / "s.yaml"
    p.write_text("name: e\nrun: {dt_s: 1e-3, duration_s: 2e0}\ndetection: {latency_s: 2E-1}\n")
    s = load_scenario(str(p), ["controller.model_error.inertia=1e-2", "trajectory.duration_s=.5e1"]).to_dict()
    assert s["run"]["dt_s"] == 1e-3 and s["run"]["duration_s"] == 2.0 and s["detection"]["latency_s"] == 0.2
    assert s["controller"]["model_error"]["inertia"] == 0.01 and s["trajectory"]["duration_s"] == 5.0


@pytest.mark.parametrize("override, number", [
    ("run.dt_s=1.0e-9", "1e+10 steps"), ("run.duration_s=1.0e+9", "1e+12 steps"), ("run.dt_s=1e-9", "1e+10 steps"),
    ("run.duration_s=100000.0", "1e+08 steps"),
])
def test_runs_too_large_for_this_machine_are_refused_up_front(capsys: pytest.CaptureFixture[str], override: str,
                                                              number: str) -> None:
    code, err = ft(capsys, "run", "serial_nominal", "--set", override, "--no-figures", "--quiet")
    line = one_line(err)
    assert code == exit_codes.USAGE and number in line and "GB" in line


def test_a_long_latency_makes_the_run_too_long(capsys: pytest.CaptureFixture[str]) -> None:
    code, err = ft(capsys, "run", "serial_paper_gain1", "--set", "detection.latency_s=1.0e+6", "--quiet")
    assert code == exit_codes.USAGE and "steps" in one_line(err)


def test_set_errors_name_the_argument(capsys: pytest.CaptureFixture[str]) -> None:
    for item in ("run.dt_s=abc", "faults.0.time_s=-1", "controller.gains=IV", "robot.kind=delta"):
        code, err = ft(capsys, "run", "serial_paper_gain1", "--set", item, *SHORT[2:])
        line = one_line(err)
        assert code == exit_codes.USAGE and f"--set {item}" in line and "serial_paper_gain1.yaml" not in line


def test_a_plant_safe_stop_fails_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    from ft_controller import controller_core

    compute = controller_core.ControllerCore.compute

    def nan_at_50(self, sample, desired, mode):  # noqa: ANN001, ANN202
        tau = compute(self, sample, desired, mode)
        return np.full_like(tau, np.nan) if sample.step == 50 else tau

    monkeypatch.setattr(controller_core.ControllerCore, "compute", nan_at_50)
    code = cli.main(["run", "serial_nominal", "--out", str(tmp_path), *SHORT])
    err = capsys.readouterr().err
    assert code == exit_codes.FAILED and "invalid torque command at step 50" in err
    assert (tmp_path / "summary.json").exists()


def test_a_supervisor_safe_stop_is_an_outcome_not_a_failure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["run", "serial_paper_gain1", "--out", str(tmp_path), "--no-figures"])
    out = capsys.readouterr().out
    assert code == exit_codes.OK and '"success": false' in out and '"safe_stop": "' in out
