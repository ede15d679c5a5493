"""The plants never integrate into non-finite or absurd states (ft_sim.plant_guard); a run that would
ends in a safe stop with its reason in the events and the summary.

The regression case is one of the 22 non-finite runs of the campaign serial_tolerance_map (phi2 failing
at 6.0 s, 200 ms detection, gain I, 1 % model error): before the guard its positions became NaN at
6.119 s; now the simulator stops it at the speed bound with finite, bounded arrays.
"""

from __future__ import annotations

import numpy as np
import pytest

from ft_bringup.direct_runner import simulate
from ft_bringup.summary import compute_summary
from ft_msgs_py.codes import Strategy
from ft_msgs_py.layouts import SupervisorOutput
from ft_robot_models.fivebar import PAPER_Q0_ACTIVE_DEG, FiveBarModel, paper_fivebar_geometry
from ft_robot_models.serial_robot import serial_dynamics
from ft_scenario.scenario import load_scenario
from ft_sim.actuators import ActuatorBank
from ft_sim.fivebar_plant import FiveBarPlant
from ft_sim.plant_guard import MAX_JOINT_SPEED_RAD_S, PlantDiverged
from ft_sim.serial_plant import SerialPlant
from ft_sim.simulator_core import build_simulator_core

DT = 1e-3
NO_BRAKE = np.zeros(4, dtype=bool)


def _serial(**kw) -> SerialPlant:
    return SerialPlant(serial_dynamics(), np.radians([13.0, 9.0, 26.0, 9.0]), np.zeros(4), DT,
                       ActuatorBank(4, DT, []), **kw)


def _fivebar(**kw) -> FiveBarPlant:
    model = FiveBarModel(paper_fivebar_geometry())
    q0 = model.ik(model.ee_position(np.r_[np.radians(PAPER_Q0_ACTIVE_DEG), 0.0, 0.0]))
    return FiveBarPlant(model, q0, np.zeros(4), DT, ActuatorBank(4, DT, []), **kw)


@pytest.mark.parametrize("make", [_serial, _fivebar], ids=["serial", "fivebar"])
def test_an_overflowing_step_is_refused_and_the_state_kept(make) -> None:
    plant = make()
    plant.step(np.array([5.0, 2.0, 1.0, 0.0]), NO_BRAKE)
    q, qd, k = plant.q.copy(), plant.qd.copy(), plant.step_index
    with pytest.raises(PlantDiverged) as info:
        plant.step(np.array([1e300, -1e300, 1e300, 0.0]), NO_BRAKE)  # finite, but overflows in RK4
    assert info.value.step == k and "diverged at step" in str(info.value)
    assert np.array_equal(plant.q, q) and np.array_equal(plant.qd, qd) and plant.step_index == k


@pytest.mark.parametrize("make", [_serial, _fivebar], ids=["serial", "fivebar"])
def test_the_speed_bound_trips_on_the_first_step_past_it(make) -> None:
    bound = 0.05
    plant = make(max_speed_rad_s=bound)
    tau = np.array([40.0, -30.0, 0.0, 0.0])
    for _ in range(1000):
        q, qd = plant.q.copy(), plant.qd.copy()
        try:
            plant.step(tau, NO_BRAKE)
        except PlantDiverged as exc:
            assert exc.speed_rad_s > bound and f"exceeds the {bound:g} rad/s bound" in exc.detail
            assert plant.joint_names[exc.joint] in exc.detail
            assert np.array_equal(plant.q, q) and np.array_equal(plant.qd, qd)
            assert np.abs(plant.qd).max() <= bound
            return
        assert np.abs(plant.qd).max() <= bound
    pytest.fail("the arm never reached the speed bound")


def test_simulator_safe_stops_on_absurd_commands_and_stays_finite() -> None:
    """Random finite commands of absurd size: every sample stays finite and within the bound, and the
    run ends in exactly one safe stop naming the divergence (general guard, both robots' core path)."""
    rng = np.random.default_rng(7)
    for name in ("serial_nominal", "parallel_nominal"):
        core = build_simulator_core(load_scenario(name))
        mode = SupervisorOutput.initial(core.n, Strategy.FAILURE_POINT)
        for _ in range(40):
            core.step(rng.choice([-1.0, 1.0], core.n) * 10.0 ** rng.uniform(2, 300, core.n), mode)
            sample = core.sample()
            assert np.isfinite(sample.position).all() and np.isfinite(sample.velocity).all()
            assert np.abs(sample.velocity).max() <= MAX_JOINT_SPEED_RAD_S
            assert np.isfinite(core.ee_pose()).all()
        events = core.pop_events()
        assert [e["event"] for e in events].count("SAFE_STOP") == 1, name
        assert any(e["event"] == "PLANT_DIVERGED" for e in events), name
        assert core.safe_stopped and core.safe_stop_reason.startswith("plant state diverged at step"), name


def test_campaign_case_phi2_at_6s_ends_in_a_safe_stop_not_in_nan() -> None:
    scenario = load_scenario("serial_paper_gain1", ["faults.0.joint=phi2", "faults.0.time_s=6.0",
                                                    "run.duration_s=6.25"])
    arrays = simulate(scenario)
    for name in ("position", "velocity", "effort", "command", "ee_pose"):
        assert np.isfinite(getattr(arrays, name)).all(), name
    assert np.abs(arrays.velocity).max() <= MAX_JOINT_SPEED_RAD_S
    diverged = [e for e in arrays.events if e["event"] == "PLANT_DIVERGED"]
    assert len(diverged) == 1 and 6.0 < diverged[0]["time_s"] < 6.2  # before the 200 ms detection
    assert diverged[0]["speed_rad_s"] > MAX_JOINT_SPEED_RAD_S
    summary = compute_summary(arrays.record(scenario))
    assert summary["success"] is False
    assert summary["safe_stop"].startswith("plant state diverged at step")
