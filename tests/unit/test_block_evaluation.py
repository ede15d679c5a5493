"""Block evaluation in the loop: the nominal motion and path ahead, the serial tip poses in blocks.

Each block form must give, row for row, bit for bit what the per-step form gives (the loop's numbers
may not move): the 4-5-6 motion (``evaluate_many``), the tip's pose and derivatives
(``ee_derivatives_many``), the tip pose (``fk_many``, the plant's ``tip_poses``), and the planner's
``NominalAhead`` rows, also when asked out of order, for another offset or past the motion's end.
"""

from __future__ import annotations

import numpy as np
import pytest

from ft_robot_models.planar_kinematics import PlanarChain
from ft_scenario.scenario import load_scenario
from ft_sim.simulator_core import build_simulator_core
from ft_supervisor.planner_kinematics import AHEAD_STEPS, NominalAhead, build_planner_kinematics
from ft_supervisor.trajectories import Poly456Trajectory


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.fixture
def motion() -> Poly456Trajectory:
    return Poly456Trajectory(np.deg2rad([-40.0, 70.0, 25.0, -80.0]), np.deg2rad([95.0, -30.0, 60.0, 10.0]),
                             3.7, t0_s=0.4)


def test_evaluate_many_is_evaluate_row_for_row(motion: Poly456Trajectory) -> None:
    t = np.concatenate([np.arange(0, 5000) * 0.001, [0.4, 4.1, 4.1 + 1e-12, -1.0]])
    q, qd, qdd = motion.evaluate_many(t)
    for i, ti in enumerate(t.tolist()):
        for got, want in zip((q[i], qd[i], qdd[i]), motion.evaluate(ti), strict=True):
            assert _same(got, want), (ti, got, want)


def test_ee_derivatives_and_fk_many_are_the_per_state_forms(motion: Poly456Trajectory) -> None:
    rng = np.random.default_rng(7)
    chain = PlanarChain([1.0, 0.8, 0.6, 0.35], base_xy=(0.2, -0.1), base_angle=0.3)
    q = rng.uniform(-4, 4, (400, 4))
    qd, qdd = rng.normal(0, 3, (400, 4)), rng.normal(0, 30, (400, 4))
    poses, vels, accs = chain.ee_derivatives_many(q, qd, qdd)
    tips = chain.fk_many(q)
    for i in range(q.shape[0]):
        pose, vel, acc = chain.ee_derivatives(q[i], qd[i], qdd[i])
        assert _same(poses[i], pose) and _same(vels[i], vel) and _same(accs[i], acc)
        assert _same(tips[i], chain.fk(q[i]))


def test_plant_tip_poses_are_tip_pose() -> None:
    sim = build_simulator_core(load_scenario("serial_nominal"))
    assert sim.has_ee_poses
    rng = np.random.default_rng(3)
    q = rng.uniform(-7, 7, (300, 4))
    poses = sim.ee_poses(q)
    for i in range(q.shape[0]):
        sim.plant.q = q[i].copy()
        assert _same(poses[i], sim.ee_pose())
    assert not build_simulator_core(load_scenario("parallel_nominal")).has_ee_poses


def test_nominal_ahead_rows_in_and_out_of_order() -> None:
    kin = build_planner_kinematics(load_scenario("serial_nominal"))
    dt = 0.001
    ahead = NominalAhead(kin._nominal, kin.chain)
    steps = [*range(0, 2 * AHEAD_STEPS + 20), 9990, 10010, 17, 3, 11000, 11001]
    for offset in (0.0, 0.0371):
        for step in steps:
            row = ahead.row(step, dt, offset)
            tau = step * dt - offset
            want = (*kin.nominal(tau), *kin.path(tau))
            assert all(_same(g, w) for g, w in zip(row, want, strict=True)), (step, offset)
    q = ahead.row(5, dt, 0.0)[0]
    with pytest.raises(ValueError):  # shared rows are read-only
        q[0] = 1.0
    planner_rows = kin.ahead(42, dt, 0.0)
    assert all(_same(g, w) for g, w in zip(planner_rows, (*kin.nominal(0.042), *kin.path(0.042)), strict=True))


def test_the_planners_flat_rows_are_its_desired_states() -> None:
    """The nominal phase's DesiredState carries its block's flat row: ``to_array()`` bit for bit, with the
    mode's controlled mask; another mask starts a new block and leaves the rows handed out unchanged."""
    from ft_supervisor.planner_core import build_planner_core  # noqa: PLC0415
    from ft_supervisor.supervisor_core import build_supervisor_core  # noqa: PLC0415

    scenario = load_scenario("serial_nominal")
    planner, mode = build_planner_core(scenario), build_supervisor_core(scenario).initial_mode()
    sample = build_simulator_core(scenario).sample()
    kept = []
    for step in [*range(0, AHEAD_STEPS + 30), 9999, 10000, 10001]:
        d = planner.desired(step, sample, mode)
        assert d.flat is not None and not d.flat.flags.writeable
        assert _same(d.flat, d.to_array()), step
        kept.append((d, d.to_array()))
    partial = type(mode)(**{**mode.__dict__, "active": np.array([True, False, True, True])})
    d = planner.desired(AHEAD_STEPS + 30, sample, partial)
    assert _same(d.flat, d.to_array()) and d.flat[1 + 3 * 4:1 + 4 * 4].tolist() == [1.0, 0.0, 1.0, 1.0]
    assert all(_same(old.flat, array) for old, array in kept)
    from dataclasses import replace  # noqa: PLC0415

    assert replace(d, position=d.position.copy()).flat is None  # a changed record has no flat row


def test_the_truths_health_is_shared_until_it_changes() -> None:
    """``SimulatorCore.truth`` hands out one read-only health array while nothing changes it, and the
    plant's own ``health()`` at the fault's onset step and after a lock."""
    scenario = load_scenario("serial_paper_gain1", ["faults.0.time_s=0.005"])
    sim = build_simulator_core(scenario)
    from ft_supervisor.supervisor_core import build_supervisor_core  # noqa: PLC0415

    mode = build_supervisor_core(scenario).initial_mode()
    seen = []
    for k in range(12):
        truth = sim.truth()
        assert not truth.health.flags.writeable and truth.step == k
        assert truth.health.tolist() == sim.plant.health().tolist(), k
        seen.append(truth.health)
        if k == 8:
            sim.plant.force_lock(2)
        sim.step(np.zeros(4), mode)
    # step 5: the onset; step 6: after the onset event (a plant event: looked at again); step 9: the lock
    assert seen[1] is seen[4] and seen[5] is not seen[4] and seen[6] is seen[8] and seen[9] is not seen[8]
