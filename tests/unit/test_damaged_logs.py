"""Damaged logs say so (issue 14, item 6): ``report``, ``replay --rerun supervisor`` and ``recover`` on
a truncated or corrupted log state what is missing and exit 1 unless ``--allow-partial``; ``recover``
of a file with no recoverable message exits 1 and writes nothing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from ft_bringup import cli, exit_codes

#: The paper's serial failure on a 2 s path (tests/integration/conftest.py SHORT_FAILURE): 2,000 steps.
FAILURE = ["trajectory.duration_s=2.0", "faults.0.time_s=0.94", "detection.latency_s=0.04",
           "recovery.emergency_s=0.02", "recovery.recovery_s=0.1"]


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("whole")
    sets = [a for item in FAILURE for a in ("--set", item)]
    assert cli.main(["run", "serial_paper_gain1", *sets, "--out", str(out), "--no-figures", "--quiet"]) == 0
    return out / "run.mcap"


def corrupted(log: Path, tmp: Path) -> Path:
    """A copy with bytes flipped in the middle of the middle chunk's compressed records (its CRC or its
    decompression fails), wherever that chunk lies in the file: the middle of the file itself may fall
    on a record header or a message index, whose damage reads otherwise."""
    with log.open("rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    chunk = chunks[len(chunks) // 2]
    assert chunk.chunk_length > 1024, "the middle chunk is too small to hold a damaged middle"
    data = bytearray(log.read_bytes())
    mid = chunk.chunk_start_offset + chunk.chunk_length // 2
    for i in range(mid, mid + 16):
        data[i] ^= 0x5A
    p = tmp / "corrupt.mcap"
    p.write_bytes(bytes(data))
    return p


def truncated(log: Path, tmp: Path, size: int | None = None) -> Path:
    data = log.read_bytes()
    p = tmp / f"cut{size}.mcap"
    p.write_bytes(data[: size if size is not None else int(len(data) * 0.6)])
    return p


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    return code, cap.out, cap.err


def test_whole_log_is_fine(log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, _ = run(capsys, "report", str(log), "--out", str(tmp_path / "r"), "--no-figures")
    assert code == exit_codes.OK
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["log_damage"] is None and summary["failures"]
    assert run(capsys, "recover", str(log), "-o", str(tmp_path / "c.mcap"))[0] == exit_codes.OK


@pytest.mark.parametrize("damage", [corrupted, truncated])
def test_report_says_what_is_missing(log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], damage) -> None:  # noqa: ANN001
    bad = damage(log, tmp_path)
    code, _, err = run(capsys, "report", str(bad), "--out", str(tmp_path / "r"), "--no-figures")
    assert code == exit_codes.FAILED
    assert "damaged log" in err and "steps missing" in err and "--allow-partial" in err
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["log_damage"] and summary["success"] is False and summary["complete"] is False
    code, _, err = run(capsys, "report", str(bad), "--out", str(tmp_path / "r2"), "--no-figures", "--allow-partial")
    assert code == exit_codes.OK and "damaged log" in err


@pytest.mark.parametrize("damage", [corrupted, truncated])
def test_rerun_says_what_is_missing(log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], damage) -> None:  # noqa: ANN001
    bad = damage(log, tmp_path)
    code, _, err = run(capsys, "replay", str(bad), "--rerun", "supervisor")
    assert code == exit_codes.FAILED and "damaged log" in err and "steps missing" in err
    code, out, err = run(capsys, "replay", str(bad), "--rerun", "supervisor", "--allow-partial")
    assert code == exit_codes.OK and "identical" in out and "damaged log" in err


def test_recover_of_a_truncated_log(log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = truncated(log, tmp_path)
    code, _, err = run(capsys, "recover", str(bad), "-o", str(tmp_path / "a.mcap"))
    assert code == exit_codes.FAILED and "lost" in err and (tmp_path / "a.mcap").exists()
    code, _, _ = run(capsys, "recover", str(bad), "-o", str(tmp_path / "b.mcap"), "--allow-partial")
    assert code == exit_codes.OK


def test_recover_with_nothing_recoverable(log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = truncated(log, tmp_path, 100)
    code, _, err = run(capsys, "recover", str(bad), "-o", str(tmp_path / "none.mcap"), "--allow-partial")
    assert code == exit_codes.FAILED and "no recoverable message" in err
    assert not (tmp_path / "none.mcap").exists()
