"""Scenario validation: every bad input gives one line naming the file, the field and the value, exit 2."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from ft_bringup.cli import main
from ft_scenario.scenario import ScenarioError, load_scenario, shipped_scenarios

GOOD = """
name: t
robot: {kind: serial}
faults:
  - {joint: phi3, time_s: 4.7}
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scenario.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "field", "value"),
    [
        (GOOD + "colour: red\n", "colour", "'red'"),  # unknown key
        (GOOD.replace("{kind: serial}", "{kind: serial, gravity_m_s2: strong}"), "robot.gravity_m_s2", "'strong'"),
        (GOOD.replace("phi3", "phi7"), "faults[0].joint", "'phi7'"),  # no such joint
        (GOOD.replace("4.7", "12.0"), "faults[0].time_s", "12.0"),  # outside the run
        (GOOD.replace("4.7", "-1.0"), "faults[0].time_s", "-1.0"),
        (GOOD + "controller: {gains: {kv: 15, kp: -74, ki: 120}}\n", "controller.gains.kp", "-74"),
        (GOOD + "controller: {gains: {kv: 0, kp: 74, ki: 120}}\n", "controller.gains.kv", "0"),
        (GOOD + "run: {dt_s: .nan}\n", "run.dt_s", "nan"),
        (GOOD + "controller: {gains: {kv: .nan, kp: 74, ki: 120}}\n", "controller.gains.kv", "nan"),
        (GOOD + "controller: {gains: IV}\n", "controller.gains", "'IV'"),
        (GOOD + "recovery: {strategy: teleport}\n", "recovery.strategy", "'teleport'"),
        (GOOD.replace("{kind: serial}", "{kind: serial, lengths_m: [1, 1, 1]}"), "robot.lengths_m", "[1.0, 1.0, 1.0]"),
    ],
)
def test_each_validation_error_names_file_field_value(tmp_path, capsys, text, field, value):
    path = write(tmp_path, text)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and field in err and value in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "run.mcap").exists()


def test_set_override_is_validated_like_the_file(tmp_path, capsys):
    code = main(["run", "serial_paper_gain1", "--out", str(tmp_path), "--set", "faults.0.time_s=20", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "faults[0].time_s" in err and "20" in err


def test_missing_scenario_and_bad_yaml(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.yaml"), "--quiet"]) == 2
    assert "nope.yaml" in capsys.readouterr().err
    bad = write(tmp_path, "robot: [unclosed\n")
    assert main(["run", str(bad), "--quiet"]) == 2
    assert str(bad) in capsys.readouterr().err


def test_defaults_are_filled_and_stable():
    s = load_scenario("serial_paper_gain1").to_dict()
    assert s["run"]["dt_s"] == 0.001
    assert s["run"]["duration_s"] == pytest.approx(10.8)  # 10 s path + 0.8 s of failure_point delay
    assert s["faults"][0] == {"joint": "phi3", "time_s": 4.7, "kind": "full", "effectiveness": 0.0,
                              "torque_limit_nm": math.inf}
    assert s["robot"]["lengths_m"] == [1.0, 1.0, 1.0, 1.0]
    with pytest.raises(ScenarioError):
        load_scenario("serial_paper_gain1", ["controller.gains.kv"])  # no '='


def test_every_shipped_scenario_loads():
    for name in shipped_scenarios():
        assert load_scenario(name).name == name


def test_cli_binary_reports_one_line_not_a_traceback(tmp_path):
    path = write(tmp_path, GOOD + "colour: red\n")
    ft = Path(sys.executable).with_name("ft")
    proc = subprocess.run([str(ft), "run", str(path), "--quiet"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "colour" in proc.stderr


def test_bench_refuses_a_repeat_count_below_one(capsys):
    assert main(["bench", "--repeat", "0"]) == 2
    assert "--repeat: expected a count >= 1, got 0" in capsys.readouterr().err
