"""The typed scenario (``ft_scenario.model``): plain-data round trips, the schema read from the typed
sections, and the derived values against the code that acts on them."""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
import yaml

from ft_scenario import model
from ft_scenario.scenario import SCHEMA, dump_scenario, load_scenario, shipped_scenarios, validate_scenario
from ft_sim.actuators import ActuatorFault
from ft_supervisor.supervisor_core import build_supervisor_core


@pytest.mark.parametrize("name", shipped_scenarios())
def test_plain_round_trip_and_dump(name, tmp_path):
    s = load_scenario(name)
    plain = s.to_dict()
    assert validate_scenario(plain) == s and validate_scenario(s) == s  # a filled scenario validates to itself
    dump_scenario(s, tmp_path / "scenario.yaml")
    assert yaml.safe_load((tmp_path / "scenario.yaml").read_text()) == plain
    assert load_scenario(str(tmp_path / "scenario.yaml")) == s
    assert pickle.loads(pickle.dumps(s)) == s and hash(s) == hash(validate_scenario(plain))


def test_typed_values_are_immutable_tuples():
    s = load_scenario("parallel_paper")
    assert isinstance(s.robot.joint_names, tuple) and isinstance(s.faults, tuple)
    assert s.faults[0] == model.Fault("leg2_phi2", 4.7, "full", 0.0, math.inf)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.run.dt_s = 0.002  # type: ignore[misc]
    g = load_scenario("serial_paper_gain1", ["controller.gains={kv: [1, 2, 3, 4], kp: 2, ki: 3}"]).controller.gains
    assert g == model.Gains((1.0, 2.0, 3.0, 4.0), 2.0, 3.0)


def test_schema_is_read_from_the_typed_sections():
    def leaves(schema, prefix=""):
        for key, spec in schema.items():
            if isinstance(spec, dict):
                yield from leaves(spec, f"{prefix}{key}.")
            else:
                yield f"{prefix}{key}"

    def typed(cls, prefix=""):
        for f in dataclasses.fields(cls):
            if "section" in f.metadata:
                yield from typed(f.metadata["section"], f"{prefix}{f.name}.")
            else:
                yield f"{prefix}{f.name}"

    assert list(leaves(SCHEMA)) == list(typed(model.Scenario))
    assert SCHEMA["run"]["dt_s"].default == model.Run().dt_s == 0.001


@pytest.mark.parametrize("name", ["serial_paper_gain1", "parallel_paper", "serial_observer_gain1"])
def test_derived_values_match_the_cores(name):
    s = load_scenario(name, ["run.dt_s=0.0007"])  # a step that does not divide the times evenly
    assert s.num_steps == int(round(s.run.duration_s / s.run.dt_s))
    assert s.run.dt_ns == 700_000
    for fault, onset, j in zip(s.faults, s.onset_steps, s.fault_joints, strict=True):
        assert onset == ActuatorFault(j, fault.time_s, fault.kind).onset_step(s.run.dt_s)
        assert s.robot.joint_names[j] == fault.joint
    theirs = build_supervisor_core(s).initial_mode()
    np.testing.assert_array_equal(s.initial_mode().to_array(), theirs.to_array())
    assert np.array(s.initial_active).sum() == len(s.trajectory.joints)
