"""Progress output: the bar of long work, ``--quiet`` printing nothing, the paper run's short table."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from ft_bringup import progress
from ft_bringup.cli import main
from ft_bringup.paper import short_table


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_bar_on_a_terminal_updates_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(progress, "REFRESH_S", 0.0)
    out = _Tty()
    bar = progress.ProgressBar(4, stream=out)
    bar.start("serial_paper_gain1", 0.001)
    bar.sim(5000, 10000, "NORMAL")
    bar.start("parallel_paper", 0.001)
    bar.sim(2500, 10000, "RECOVERY")
    bar.close()
    text = out.getvalue()
    assert text.count("\n") == 1 and text.endswith("\n")  # one line, redrawn with \r
    last = text.rstrip("\n").split("\r")[-1]
    assert last.startswith("[" + "#" * 6 + "." * 18 + "] 2/4 parallel_paper: t =   2.50 / 10.00 s")
    assert "steps/s" in last and "recovery" in last


def test_bar_elsewhere_prints_a_line_per_item_and_quiet_nothing() -> None:
    out = io.StringIO()
    bar = progress.ProgressBar(2, stream=out)
    bar.start("a")
    bar.sim(10, 100, "NORMAL")
    bar.start("b")
    bar.close()
    assert out.getvalue() == "[1/2] a\n[2/2] b\n"
    quiet = io.StringIO()
    bar = progress.ProgressBar(2, quiet=True, stream=quiet)
    bar.start("a")
    bar.close()
    assert quiet.getvalue() == ""


def test_ft_run_quiet_prints_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "serial_nominal", "--set", "run.duration_s=0.2", "--no-figures", "--quiet",
                 "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert (captured.out, captured.err) == ("", "")
    assert (tmp_path / "summary.json").is_file()


def test_short_table_names_each_run_and_the_report() -> None:
    runs = {"serial_paper_gain1": {"safe_stop": "unreachable", "success": False, "peak_ee_deviation_m": 1.234,
                                   "wall_time_s": 2.5, "stages": {"failure": 4.7}},
            "serial_paper_gain1_latency20ms": {"safe_stop": None, "success": True, "peak_ee_deviation_m": 0.0659,
                                               "wall_time_s": 2.4, "stages": {"failure": 4.7}},
            "serial_nominal": {"safe_stop": None, "success": True, "peak_ee_deviation_m": 1e-4,
                               "wall_time_s": 2.0, "stages": {"failure": None}}}
    text = short_table(runs, Path("runs/paper/paper_report.md"), 40.0)
    lines = text.splitlines()
    assert len(lines) == 5 and "safe stop" in lines[1] and "recovers" in lines[2] and "0.0659" in lines[2]
    assert "ok (no failure)" in lines[3]
    assert lines[-1] == "3 runs in 40 s; the report (animations first): runs/paper/paper_report.md"
