"""Golden numbers: every shipped scenario's summary, and the paper report, equal those of main 0da6e10.

``tests/golden/paper_report.json`` is the ``paper_report.json`` that ``ft run paper --no-figures``
wrote on main 0da6e10 (the commit before the structure step of issue 10), without the wall times.
The default suite runs each shipped scenario with ``ft run NAME --no-figures`` and compares its
summary.json; ``FT_GOLDEN=full`` also runs ``ft run paper`` (all 34 runs, 2 to 4 min) and compares
every run and the claims table.

Equal means: same keys, same strings, booleans and integers, same nulls; a float may differ only by
one unit in the last decimal the summary keeps (the summaries round to 6 or 9 decimals, so a change
of one ulp in the physics can flip the last printed digit, nothing more).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

from ft_bringup.cli import main as ft_main

GOLDEN = json.loads((Path(__file__).parents[1] / "golden" / "paper_report.json").read_text())
SHIPPED = GOLDEN["shipped"]  # the shipped scenarios of 0da6e10
SCENARIOS = Path(__file__).parents[2] / "ros2_ws" / "ft_bringup" / "ft_bringup" / "config" / "scenarios"
IGNORED = {"wall_time_s", "shipped"}


def _decimals(x: float) -> int:
    text = repr(x)
    if "e" in text or "E" in text:
        return 12
    return len(text.split(".")[1]) if "." in text else 0


def differences(golden: Any, actual: Any, where: str = "") -> list[str]:
    """Every place where ``actual`` is not ``golden`` (floats to one unit in their last kept decimal)."""
    if isinstance(golden, dict) and isinstance(actual, dict):
        out: list[str] = []
        for key in sorted(set(golden) | set(actual)):
            if key in IGNORED:
                continue
            if key not in golden or key not in actual:
                out.append(f"{where}.{key}: only in {'golden' if key in golden else 'actual'}")
                continue
            out += differences(golden[key], actual[key], f"{where}.{key}")
        return out
    if isinstance(golden, list) and isinstance(actual, list):
        if len(golden) != len(actual):
            return [f"{where}: length {len(actual)}, golden {len(golden)}"]
        return [d for i, (g, a) in enumerate(zip(golden, actual, strict=True))
                for d in differences(g, a, f"{where}[{i}]")]
    if isinstance(golden, float) and isinstance(actual, (int, float)) and not isinstance(actual, bool):
        unit = 10.0 ** -_decimals(golden)
        if abs(actual - golden) <= 1.01 * unit:
            return []
        return [f"{where}: {actual!r}, golden {golden!r}"]
    if type(golden) is not type(actual) or golden != actual:
        return [f"{where}: {actual!r}, golden {golden!r}"]
    return []


def test_the_golden_file_holds_every_shipped_scenario() -> None:
    assert sorted(p.stem for p in SCENARIOS.glob("*.yaml")) == SHIPPED
    assert set(SHIPPED) <= set(GOLDEN["runs"])


def test_differences_sees_a_changed_number_and_forgives_a_last_digit() -> None:
    golden = {"a": 1.234567, "b": [1, "x", None], "c": True}
    assert differences(golden, {"a": 1.234568, "b": [1, "x", None], "c": True}) == []
    assert differences(golden, {"a": 1.234569, "b": [1, "x", None], "c": True}) == [
        ".a: 1.234569, golden 1.234567"]
    assert differences(golden, {"a": 1.234567, "b": [1, "y", None], "c": True}) == [".b[1]: 'y', golden 'x'"]
    assert differences(golden, {"a": 1.234567, "b": [1, "x", 0.0], "c": True})
    assert differences(golden, {"a": 1.234567, "b": [1, "x", None]}) == [".c: only in golden"]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_summary_equals_main_before_the_structure_step(name: str, tmp_path: Path) -> None:
    assert ft_main(["run", name, "--no-figures", "--quiet", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert differences(GOLDEN["runs"][name], summary) == []


@pytest.mark.skipif(os.environ.get("FT_GOLDEN") != "full", reason="FT_GOLDEN=full: the whole paper report")
def test_paper_report_equals_main_before_the_structure_step(tmp_path: Path) -> None:
    assert ft_main(["run", "paper", "--no-figures", "--quiet", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "paper_report.json").read_text())
    assert differences({k: GOLDEN[k] for k in ("claims", "runs")}, report) == []
