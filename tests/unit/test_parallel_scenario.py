"""The shipped five-bar scenarios, and parallel_paper run end to end by the direct runner.

The run goes through ``direct_runner.simulate`` unchanged; the test only wraps the simulator's
``plant.step`` (to read the closure error after every step) and the supervisor's ``update`` (to keep
every mode), by patching the core factories the runner calls.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import ft_bringup.direct_runner as direct_runner
from ft_msgs_py.codes import Stage
from ft_scenario.model import ModelError
from ft_scenario.scenario import load_scenario
from ft_supervisor.planner_core import build_planner_core

PARALLEL = ("parallel_nominal", "parallel_paper", "parallel_gain2")
# measured on parallel_paper: max |p - path| after the last recovery (7.3 s .. 11.6 s) = 0.63 mm,
# RMS 0.24 mm (nominal run without faults: max 1.0 mm, from the 1 % model error); bounds = 2 x measured
EE_MAX_AFTER_RECOVERY_M = 1.25e-3
EE_RMS_AFTER_RECOVERY_M = 0.48e-3


@pytest.mark.parametrize("name", PARALLEL)
def test_parallel_scenarios_load(name: str) -> None:
    s = load_scenario(name)
    robot = s.robot
    assert robot.kind == "fivebar" and robot.base_separation_m == 0.5 and robot.leg2_elbow == 1
    assert s.trajectory.joints == ("leg1_phi1", "leg1_phi2")
    assert s.controller.model_error == ModelError(inertia=0.01, com=0.01, mass=0.0)
    assert s.controller.gains == ("II" if name == "parallel_gain2" else "I")
    faults = [(f.joint, f.time_s, f.kind) for f in s.faults]
    if name == "parallel_nominal":
        assert faults == [] and s.run.duration_s == 10.0
    else:
        assert faults == [("leg2_phi2", 4.7, "full"), ("leg1_phi2", 6.5, "full")]
        assert s.detection.latency_s == 0.2 and s.recovery.strategy == "failure_point"
        assert s.run.duration_s == pytest.approx(11.6)


@pytest.fixture(scope="module")
def paper_run() -> dict[str, Any]:
    scenario = load_scenario("parallel_paper")
    closure: list[float] = []
    modes: list[Any] = []
    build_sim, build_sup = direct_runner.build_simulator_core, direct_runner.build_supervisor_core

    def sim_factory(s: Any) -> Any:
        sim = build_sim(s)
        step = sim.plant.step

        def step_and_measure(tau: np.ndarray, brake: np.ndarray | None = None, **kwargs: Any) -> None:
            step(tau, brake, **kwargs)
            closure.append(sim.plant.closure_error())

        sim.plant.step = step_and_measure
        return sim

    def sup_factory(s: Any) -> Any:
        sup = build_sup(s)
        update = sup.update

        def update_and_keep(*args: Any) -> Any:
            mode = update(*args)
            modes.append(mode)
            return mode

        sup.update = update_and_keep
        return sup

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(direct_runner, "build_simulator_core", sim_factory)
        mp.setattr(direct_runner, "build_supervisor_core", sup_factory)
        arrays = direct_runner.simulate(scenario)
    return {"scenario": scenario, "arrays": arrays, "closure": np.array(closure), "modes": modes}


def test_paper_run_completes_on_the_closure(paper_run: dict[str, Any]) -> None:
    arrays = paper_run["arrays"]
    assert arrays.safe_stop_reason == ""
    assert arrays.position.shape == (11601, 4) and np.isfinite(arrays.position).all()
    assert paper_run["closure"].shape == (11600,)
    assert paper_run["closure"].max() < 1e-9


def test_failed_actuators_deliver_exactly_zero(paper_run: dict[str, Any]) -> None:
    effort = paper_run["arrays"].effort  # effort[k]: torque applied over [t_{k-1}, t_k)
    for joint, onset in ((3, 4700), (1, 6500)):
        assert effort[onset, joint] != 0.0  # still working over the interval before the onset
        assert np.array_equal(effort[onset + 1:, joint], np.zeros(effort.shape[0] - onset - 1))
    assert np.all(np.abs(effort[-1000:, [0, 2]]) > 0.0)  # the two survivors carry the load


def test_active_set_and_weights_follow_the_detections(paper_run: dict[str, Any]) -> None:
    modes = paper_run["modes"]
    assert len(modes) == 11601
    active = np.array([np.flatnonzero(m.active) for m in modes])
    weights = np.array([m.weights for m in modes])
    np.testing.assert_array_equal(active[:6700], np.tile([0, 1], (6700, 1)))  # {leg1_phi1, leg1_phi2}
    np.testing.assert_array_equal(active[6700:], np.tile([0, 2], (4901, 1)))  # {leg1_phi1, leg2_phi1}
    np.testing.assert_array_equal(weights[4899], [1, 1, 1, 1])
    np.testing.assert_array_equal(weights[4900], [1, 1, 1, 0])  # detected 200 ms after 4.7 s
    np.testing.assert_array_equal(weights[6699], [1, 1, 1, 0])
    np.testing.assert_array_equal(weights[6700:], np.tile([1, 0, 1, 0], (4901, 1)))
    assert modes[7300].stage == Stage.DEGRADED and modes[7299].stage == Stage.RECOVERY
    assert modes[-1].path_time_offset_s == pytest.approx(1.6)


def test_end_effector_tracks_the_path_after_the_last_recovery(paper_run: dict[str, Any]) -> None:
    arrays, scenario = paper_run["arrays"], paper_run["scenario"]
    planner = build_planner_core(scenario)
    t = arrays.time_s
    after = t >= 7.3 - 1e-9  # last recovery end (second failure 6.5 s + 0.2 + 0.1 + 0.5 s)
    tau = np.minimum(t[after] - 1.6, scenario.trajectory.duration_s)
    ref = np.array([planner.path(float(x))[0][:2] for x in tau])
    err = np.linalg.norm(arrays.ee_pose[after, :2] - ref, axis=1)
    assert err.max() < EE_MAX_AFTER_RECOVERY_M
    assert np.sqrt(np.mean(err**2)) < EE_RMS_AFTER_RECOVERY_M
    # the failures did push the end effector off the path before the recovery brought it back
    during = (t >= 4.7) & (t < 5.5)
    tau_d = np.full(during.sum(), 4.7)
    ref_d = np.array([planner.path(float(x))[0][:2] for x in tau_d])
    assert np.linalg.norm(arrays.ee_pose[during, :2] - ref_d, axis=1).max() > 0.02


def test_switch_into_an_ill_conditioned_set_is_refused():
    """With leg 2 on the other elbow branch the set {leg1_phi1, leg2_phi1} nears a singularity later on the
    path: the supervisor must refuse the switch (safe stop, reason named) instead of driving into it."""
    arrays = direct_runner.simulate(load_scenario("parallel_paper", ["robot.leg2_elbow=-1"]))
    assert "supervisor safe stop" in arrays.safe_stop_reason
    k = int(round(6.8 / 0.001))
    assert np.all(arrays.position[k + 2:] == arrays.position[k + 2])  # frozen by the holding brake


def test_diagnostics_report_the_active_set_and_its_condition(tmp_path):
    """/diagnostics carries the active joints and the condition number of that set (five-bar)."""
    from ft_bringup.bag import decode, read_messages

    scenario = load_scenario("parallel_paper", ["run.duration_s=6.75"])
    direct_runner.simulate(scenario, tmp_path / "run.mcap")
    seen = []
    for m in read_messages(tmp_path / "run.mcap", ["/diagnostics"]):
        msg = decode(m.type_name, m.data)
        stage = next(s for s in msg.status if s.name.endswith("recovery stage"))
        values = {kv.key: kv.value for kv in stage.values}
        seen.append((m.log_time_ns * 1e-9, values["active_joints"], float(values["active_set_condition"])))
    before = [v for v in seen if v[0] < 6.7]
    after = [v for v in seen if v[0] >= 6.7]
    assert before and after
    assert all(a == "leg1_phi1,leg1_phi2" for _, a, _ in before)
    assert all(a == "leg1_phi1,leg2_phi1" for _, a, _ in after)
    assert all(1.0 <= c < 50.0 for _, _, c in seen)


def test_homogeneous_term_changes_the_split_not_the_generalised_torque():
    """controller.distribution_epsilon_nm (eq. 3's secondary term) redistributes load among the actuators
    without changing S^T tau, and a failed actuator still gets exactly 0."""
    from ft_controller.controller_core import build_controller_core
    from ft_msgs_py.codes import Strategy
    from ft_msgs_py.layouts import SupervisorOutput
    from ft_msgs_py.samples import JointSample
    from ft_robot_models.robots import build_manipulator, initial_joint_positions

    base = load_scenario("parallel_paper")
    eps = load_scenario("parallel_paper", ["controller.distribution_epsilon_nm=[5.0, -3.0, 2.0, 4.0]"])
    q = initial_joint_positions(base)
    sample = JointSample(0, 0.0, q, np.zeros(4), np.zeros(4))
    mode = SupervisorOutput.initial(4, Strategy.FAILURE_POINT, np.array([True, True, False, False]))
    mode.weights = np.array([1.0, 1.0, 1.0, 0.0])  # leg2_phi2 failed: weight 0
    desired = build_planner_core(base).desired(0, sample, mode)
    tau0 = build_controller_core(base).compute(sample, desired, mode)
    tau1 = build_controller_core(eps).compute(sample, desired, mode)
    s_map = build_manipulator(base.robot).dependent_velocity_map(q, (0, 1))
    assert np.allclose(s_map.T @ tau0, s_map.T @ tau1, atol=1e-9)
    assert not np.allclose(tau0, tau1)
    assert tau0[3] == 0.0 and tau1[3] == 0.0
