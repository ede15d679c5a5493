"""Tests of the 4-5-6 polynomial, Poly456Trajectory and QuinticSegment."""

from __future__ import annotations

import numpy as np
import pytest

from ft_supervisor.trajectories import Poly456Trajectory, QuinticSegment, s456


def test_s456_boundaries_and_midpoint() -> None:
    assert s456(0.0) == (0.0, 0.0, 0.0)
    s, ds, d2s = s456(1.0)
    assert s == pytest.approx(1.0, abs=1e-15)
    assert ds == pytest.approx(0.0, abs=1e-12)
    assert d2s == pytest.approx(0.0, abs=1e-12)
    # the 4-5-6 polynomial is not symmetric: s(1/2) = 15/16 - 24/32 + 10/64 = 11/32
    assert s456(0.5)[0] == pytest.approx(11.0 / 32.0, abs=1e-15)
    # clamping
    assert s456(-0.3) == s456(0.0)
    assert s456(1.7) == s456(1.0)


def test_s456_monotone_and_derivatives() -> None:
    x = np.linspace(0.0, 1.0, 2001)
    vals = np.array([s456(xi) for xi in x])
    assert np.all(np.diff(vals[:, 0]) > 0.0)
    assert np.all(vals[:, 1] >= 0.0)
    np.testing.assert_allclose(vals[:, 0], 15 * x**4 - 24 * x**5 + 10 * x**6, atol=1e-14)
    h = 1e-6
    for xi in (0.1, 0.37, 0.5, 0.81):
        fd1 = (s456(xi + h)[0] - s456(xi - h)[0]) / (2 * h)
        fd2 = (s456(xi + h)[1] - s456(xi - h)[1]) / (2 * h)
        assert s456(xi)[1] == pytest.approx(fd1, rel=1e-7)
        assert s456(xi)[2] == pytest.approx(fd2, rel=1e-6, abs=1e-8)


def test_s456_rejects_nan() -> None:
    with pytest.raises(ValueError, match="finite"):
        s456(float("nan"))


def test_poly456_trajectory() -> None:
    qs = np.radians([0.0, 0.0, 0.0, 0.0])
    qe = np.radians([30.0, 20.0, 60.0, 20.0])
    traj = Poly456Trajectory(qs, qe, 10.0, t0_s=1.0)
    for t in (-1.0, 1.0):
        q, qd, qdd = traj.evaluate(t)
        np.testing.assert_array_equal(q, qs)
        np.testing.assert_array_equal(qd, 0.0)
        np.testing.assert_array_equal(qdd, 0.0)
    q, qd, qdd = traj.evaluate(11.0)
    np.testing.assert_array_equal(q, qe)
    np.testing.assert_array_equal(qd, 0.0)
    q, _, _ = traj.evaluate(6.0)
    np.testing.assert_allclose(q, qs + 11.0 / 32.0 * (qe - qs), atol=1e-15)
    h = 1e-5
    for t in (2.3, 4.7, 8.9):
        q, qd, qdd = traj.evaluate(t)
        np.testing.assert_allclose(qd, (traj.evaluate(t + h)[0] - traj.evaluate(t - h)[0]) / (2 * h),
                                   rtol=1e-7)
        np.testing.assert_allclose(qdd, (traj.evaluate(t + h)[1] - traj.evaluate(t - h)[1]) / (2 * h),
                                   rtol=1e-6, atol=1e-10)
    with pytest.raises(ValueError, match="duration_s"):
        Poly456Trajectory(qs, qe, 0.0)
    with pytest.raises(ValueError, match="shape"):
        Poly456Trajectory(qs, qe[:3], 1.0)


def _random_bcs(rng: np.random.Generator, m: int) -> list[np.ndarray]:
    return [rng.normal(size=m) for _ in range(6)]


@pytest.mark.parametrize("basis", ["456", "345"])
def test_quintic_boundary_conditions(basis: str) -> None:
    rng = np.random.default_rng(7)
    for _ in range(10):
        t0, dur = rng.uniform(-2.0, 5.0), rng.uniform(0.2, 3.0)
        p0, v0, a0, p1, v1, a1 = _random_bcs(rng, 4)
        seg = QuinticSegment(t0, dur, p0, v0, a0, p1, v1, a1, basis=basis)
        # the polynomial itself at the ends (evaluate clamps, so use the coefficients)
        c = seg.coefficients
        k = np.arange(7)
        np.testing.assert_allclose(c[0], p0, atol=1e-12)
        np.testing.assert_allclose(c[1] / dur, v0, atol=1e-12)
        np.testing.assert_allclose(2 * c[2] / dur**2, a0, atol=1e-12)
        np.testing.assert_allclose(c.sum(axis=0), p1, atol=1e-12)
        np.testing.assert_allclose((k[:, None] * c).sum(axis=0) / dur, v1, atol=1e-12)
        np.testing.assert_allclose((k[:, None] * (k[:, None] - 1) * c).sum(axis=0) / dur**2, a1, atol=1e-12)
        # evaluate just inside the ends tends to the boundary values
        eps = 1e-12 * dur
        for t, ref in ((t0 + eps, (p0, v0, a0)), (t0 + dur - eps, (p1, v1, a1))):
            got = seg.evaluate(t)
            for g, r in zip(got, ref, strict=True):
                np.testing.assert_allclose(g, r, atol=1e-7)
        # clamped outside, exact values
        for t, ref in ((t0 - 1.0, (p0, v0, a0)), (t0 + dur, (p1, v1, a1)), (t0 + dur + 1.0, (p1, v1, a1))):
            for g, r in zip(seg.evaluate(t), ref, strict=True):
                np.testing.assert_array_equal(g, r)


@pytest.mark.parametrize("basis", ["456", "345"])
def test_quintic_derivative_consistency(basis: str) -> None:
    rng = np.random.default_rng(11)
    p0, v0, a0, p1, v1, a1 = _random_bcs(rng, 3)
    seg = QuinticSegment(5.0, 0.5, p0, v0, a0, p1, v1, a1, basis=basis)
    h = 1e-6
    for t in np.linspace(5.02, 5.48, 7):
        _, v, a = seg.evaluate(t)
        fd_v = (seg.evaluate(t + h)[0] - seg.evaluate(t - h)[0]) / (2 * h)
        fd_a = (seg.evaluate(t + h)[1] - seg.evaluate(t - h)[1]) / (2 * h)
        np.testing.assert_allclose(v, fd_v, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(a, fd_a, rtol=1e-6, atol=1e-6)


def test_quintic_456_with_zero_end_derivatives_is_the_456_polynomial() -> None:
    qs = np.array([0.1, -0.4, 2.0])
    qe = np.array([0.7, 0.3, -1.0])
    z = np.zeros(3)
    seg = QuinticSegment(1.0, 2.5, qs, z, z, qe, z, z)
    ref = Poly456Trajectory(qs, qe, 2.5, t0_s=1.0)
    for t in np.linspace(0.5, 4.0, 36):
        for g, r in zip(seg.evaluate(t), ref.evaluate(t), strict=True):
            np.testing.assert_allclose(g, r, atol=1e-12)


def test_quintic_345_with_zero_end_derivatives_is_the_345_polynomial() -> None:
    z = np.zeros(1)
    seg = QuinticSegment(0.0, 1.0, z, z, z, np.ones(1), z, z, basis="345")
    for x in np.linspace(0.05, 0.95, 10):
        assert seg.evaluate(x)[0][0] == pytest.approx(10 * x**3 - 15 * x**4 + 6 * x**5, abs=1e-14)


def test_quintic_scalar_bcs_give_length_one_vectors() -> None:
    seg = QuinticSegment(0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0)
    p, v, a = seg.evaluate(0.5)
    assert p.shape == v.shape == a.shape == (1,)
    assert p[0] == pytest.approx(2.0 * 11.0 / 32.0, abs=1e-14)


def test_quintic_rejects_bad_input() -> None:
    z = np.zeros(2)
    with pytest.raises(ValueError, match="duration_s"):
        QuinticSegment(0.0, 0.0, z, z, z, z, z, z)
    with pytest.raises(ValueError, match="duration_s"):
        QuinticSegment(0.0, -1.0, z, z, z, z, z, z)
    with pytest.raises(ValueError, match="mismatched shapes"):
        QuinticSegment(0.0, 1.0, z, z, z, np.zeros(3), z, z)
    with pytest.raises(ValueError, match="v1 must be finite"):
        QuinticSegment(0.0, 1.0, z, z, z, z, np.array([0.0, np.inf]), z)
    with pytest.raises(ValueError, match="t0_s"):
        QuinticSegment(float("nan"), 1.0, z, z, z, z, z, z)
    with pytest.raises(ValueError, match="basis"):
        QuinticSegment(0.0, 1.0, z, z, z, z, z, z, basis="567")
    seg = QuinticSegment(0.0, 1.0, z, z, z, z, z, z)
    with pytest.raises(ValueError, match="finite"):
        seg.evaluate(float("nan"))
