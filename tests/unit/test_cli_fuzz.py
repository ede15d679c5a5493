"""Fuzz the CLI (issue 14): generated scenario files and ``--set`` values, and corrupted logs, thrown at
``ft`` in-process. Every call must end without a traceback or hang, with an exit code of the table
(``ft_bringup.exit_codes``), and a refusal (2) must be one line.

The default suite runs a short version (``SHORT``); ``FT_FUZZ=full`` (``make fuzz-full``) runs the
full size: 1,200 scenario files with ``--set`` values, 150 scenarios run for real, 150 corrupted logs.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ft_bringup import cli, exit_codes
from ft_scenario.model import Scenario
from ft_scenario.scenario import SCHEMA, resolve_scenario_path, shipped_scenarios

FULL = os.environ.get("FT_FUZZ") == "full"
N_FILES, N_RUNS, N_LOGS = (1200, 150, 150) if FULL else (150, 12, 25)
CALL_TIMEOUT_S = 60  # a call that takes longer is a hang
TABLE = set(exit_codes.TABLE)
FUZZ = settings(max_examples=N_FILES, deadline=None, derandomize=not FULL, database=None,
                suppress_health_check=list(HealthCheck))


def _paths(schema: dict[str, Any], prefix: str = "", kinds: tuple[str, ...] = ()) -> list[str]:
    out = []
    for key, spec in schema.items():
        if isinstance(spec, dict):
            out += _paths(spec, f"{prefix}{key}.", kinds)
        elif not kinds or getattr(spec, "kind", None) in kinds:
            out.append(f"{prefix}{key}")
    return out


PATHS = _paths(SCHEMA) + ["faults.0.joint", "faults.0.time_s", "faults.0.kind", "faults.0.effectiveness",
                          "faults.1.time_s", "faults.5.kind", "controller.gains.kv", "robot", "run", "faults"]
NUMERIC = [p for p in PATHS if p.endswith(("_s", "_m", "_nm", "_deg", "_kgm2", "_kg", "inertia", "com", "mass",
                                           "effectiveness", "condition", "seed", "substeps", "_s2"))]
SCALAR_NUMBERS = [p for p in _paths(SCHEMA, kinds=("float",)) if p not in ("run.duration_s", "run.dt_s")]
SPECIAL = st.sampled_from(["1e9", "1e-9", "-1e308", ".nan", ".inf", "-.inf", "~", "null", "[]", "{}", "I", "II",
                           "III", "IV", "full", "partial", "serial", "fivebar", "phi3", "leg2_phi2", "rejoin",
                           "failure_point", "0x10", "1_000", "2026-01-01", "&a [*a]", "!!binary AAAA", "'", "\"",
                           "{kv: 1, kp: 2, ki: 3}", "[1, 2, 3, 4]", "[0, 0, 0, 0]", "- a", "a: b: c", "\t", ""])
SCALARS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**15, 10**15),
                    st.text(max_size=12), st.booleans(), st.none(), SPECIAL)
VALUES = st.recursive(SCALARS, lambda c: st.lists(c, max_size=5) | st.dictionaries(st.text(max_size=8), c,
                                                                                     max_size=4), max_leaves=8)


class Hang(Exception):
    pass


def _alarm(_signum: int, _frame: Any) -> None:
    raise Hang(f"a call took more than {CALL_TIMEOUT_S} s")


def call(argv: list[str]) -> tuple[int, str]:
    """``ft argv`` in-process with stdout/stderr captured and a time limit; the traceback check is that
    no exception leaves ``cli.main``."""
    err, out = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(CALL_TIMEOUT_S)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = cli.main(argv)
            except SystemExit as exc:  # argparse
                code = int(exc.code or 0)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    text = err.getvalue()
    assert "Traceback" not in text, text
    assert code in TABLE, (argv, code, text)
    if code == exit_codes.USAGE and "usage:" not in text:
        lines = [line for line in text.splitlines() if line.strip()]
        assert len(lines) == 1, (argv, text)
    return code, text


def _set_in(tree: dict[str, Any], path: str, value: Any) -> None:
    node: Any = tree
    parts = path.split(".")
    for part in parts[:-1]:
        if isinstance(node, list):
            idx = int(part) if part.isdigit() else 0
            while len(node) <= idx:
                node.append({})
            node = node[idx]
            continue
        if not isinstance(node.get(part), dict | list):
            node[part] = [] if parts[parts.index(part) + 1].isdigit() else {}
        node = node[part]
    if isinstance(node, list):
        node.append(value)
    elif isinstance(node, dict):
        node[parts[-1]] = value


@st.composite
def scenario_files(draw: st.DrawFn) -> tuple[bytes, list[str]]:
    """A scenario file's bytes (a mutated shipped scenario, random YAML, or garbage) and --set items."""
    kind = draw(st.sampled_from(["numbers", "numbers", "mutated", "mutated", "yaml", "bytes"]))
    if kind == "bytes":
        data = draw(st.binary(max_size=200))
    elif kind == "yaml":
        data = yaml.safe_dump(draw(VALUES)).encode()
    else:
        name = draw(st.sampled_from(shipped_scenarios()))
        tree = yaml.safe_load(resolve_scenario_path(name).read_text())
        for _ in range(draw(st.integers(1, 4))):
            if kind == "numbers":  # plausible numbers: often a valid scenario
                _set_in(tree, draw(st.sampled_from(SCALAR_NUMBERS)), draw(st.floats(1e-4, 0.5)))
            else:
                _set_in(tree, draw(st.sampled_from(PATHS)), draw(VALUES))
        if draw(st.booleans()):
            tree[draw(st.text(min_size=1, max_size=6))] = draw(SCALARS)
        data = yaml.safe_dump(tree, allow_unicode=True).encode()
    sets = []
    for _ in range(draw(st.sampled_from([0, 0, 1, 2, 3]))):
        key = draw(st.sampled_from(PATHS) | st.text(max_size=10))
        value = draw(SPECIAL | st.text(max_size=10) | st.floats().map(repr))
        sets.append(f"{key}={value}" if draw(st.integers(0, 9)) else key)
    return data, sets


def _stub_run(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """``run_scenario`` replaced: the fuzz of files checks everything before a run; real runs below."""
    ran: list[int] = []

    def fake(scenario: Scenario, out: Path, *args: Any, **kwargs: Any) -> dict[str, Any]:
        ran.append(1)
        return {k: None for k in ("scenario", "stages", "peak_ee_deviation_m", "ee_rms_error_after_recovery_m",
                                  "final_ee_error_m", "success", "safe_stop", "wall_time_s")}

    monkeypatch.setattr(cli, "run_scenario", fake)
    return ran


def test_fuzz_scenario_files_and_set_values(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    ran = _stub_run(monkeypatch)
    codes: dict[int, int] = {}
    path = tmp_path / "s.yaml"

    @FUZZ
    @given(scenario_files())
    def one(case: tuple[bytes, list[str]]) -> None:
        data, sets = case
        path.write_bytes(data)
        argv = ["run", str(path), "--out", str(tmp_path / "out"), "--no-figures", "--quiet"]
        for item in sets:
            argv += ["--set", item]
        code, _ = call(argv)
        codes[code] = codes.get(code, 0) + 1

    one()
    assert sum(codes.values()) >= N_FILES and codes.get(exit_codes.USAGE, 0) > 0
    print(f"\nfuzz: {sum(codes.values())} scenario files: exit codes {codes}, {len(ran)} valid", file=sys.stderr)


@st.composite
def extreme_runs(draw: st.DrawFn) -> list[str]:
    name = draw(st.sampled_from(shipped_scenarios()))
    argv = [name]
    for _ in range(draw(st.integers(1, 3))):
        value = draw(st.floats(-1e6, 1e6) | st.sampled_from([1e-9, 1e9, 0.0, -0.0, 5e-324, 1e300, 0.5, 2.0]))
        argv += ["--set", f"{draw(st.sampled_from(NUMERIC))}={value!r}"]
    return [*argv, "--set", "run.duration_s=0.03"]


def test_fuzz_runs_with_extreme_values(tmp_path: Path) -> None:
    codes: dict[int, int] = {}

    @settings(max_examples=N_RUNS, deadline=None, derandomize=not FULL, database=None,
              suppress_health_check=list(HealthCheck))
    @given(extreme_runs())
    def one(argv: list[str]) -> None:
        code, _ = call(["run", *argv, "--out", str(tmp_path / "out"), "--no-figures", "--quiet"])
        codes[code] = codes.get(code, 0) + 1

    one()
    assert sum(codes.values()) >= N_RUNS
    print(f"\nfuzz: {sum(codes.values())} extreme runs: exit codes {codes}", file=sys.stderr)


@pytest.fixture(scope="module")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("log")
    code = cli.main(["run", "serial_paper_gain1", "--set", "trajectory.duration_s=0.4", "--set", "faults.0.time_s=0.2",
                     "--set", "detection.latency_s=0.02", "--out", str(out), "--no-figures", "--quiet"])
    assert code == 0
    return out / "run.mcap"


@st.composite
def corruptions(draw: st.DrawFn, size: int) -> tuple[str, list[tuple[int, int]]]:
    kind = draw(st.sampled_from(["flip", "truncate", "zero", "insert", "flip_many"]))
    n = 40 if kind == "flip_many" else 1
    return kind, [(draw(st.integers(0, size - 1)), draw(st.integers(1, 255))) for _ in range(n)]


def _corrupt(data: bytes, kind: str, edits: list[tuple[int, int]]) -> bytes:
    buf = bytearray(data)
    for pos, val in edits:
        if kind in ("flip", "flip_many"):
            buf[pos] ^= val
        elif kind == "truncate":
            del buf[pos:]
        elif kind == "zero":
            buf[pos:pos + val] = bytes(len(buf[pos:pos + val]))
        else:
            buf[pos:pos] = bytes([val]) * val
    return bytes(buf)


def test_fuzz_corrupted_logs(small_log: Path, tmp_path: Path) -> None:
    data = small_log.read_bytes()
    codes: dict[str, dict[int, int]] = {}
    bad = tmp_path / "bad.mcap"

    @settings(max_examples=N_LOGS, deadline=None, derandomize=not FULL, database=None,
              suppress_health_check=list(HealthCheck))
    @given(corruptions(len(data)))
    def one(case: tuple[str, list[tuple[int, int]]]) -> None:
        bad.write_bytes(_corrupt(data, *case))
        for name, argv in (("report", ["report", str(bad), "--out", str(tmp_path / "r"), "--no-figures"]),
                           ("info", ["info", str(bad)]),
                           ("recover", ["recover", str(bad), "-o", str(tmp_path / "c.mcap"), "--force"]),
                           ("rerun", ["replay", str(bad), "--rerun", "supervisor", "--quiet"])):
            code, _ = call(argv)
            codes.setdefault(name, {}).setdefault(code, 0)
            codes[name][code] += 1

    one()
    assert sum(codes["report"].values()) >= N_LOGS
    print(f"\nfuzz: {N_LOGS} corrupted logs: exit codes {codes}", file=sys.stderr)
