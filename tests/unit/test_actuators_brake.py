"""Actuator faults (step-exact onset, full / partial, composition, limits), the brake law, the sensor
model. Exact comparisons unless a bound is stated."""

import math

import numpy as np
import pytest

from ft_msgs_py.codes import ActuatorHealth
from ft_sim.actuators import ActuatorBank, ActuatorFault
from ft_sim.brake import BrakeModel
from ft_sim.sensors import SensorModel

DT = 1e-3
TAU = np.array([3.0, -4.0, 5.0, -6.0])


def test_onset_is_step_exact() -> None:
    """4.7 / 1e-3 = 4700.000000000001 in floating point: the onset is step 4700, not 4701."""
    bank = ActuatorBank(4, DT, [ActuatorFault(2, 4.7, "full")])
    assert bank.onset_steps() == [(4700, 2)]
    assert np.array_equal(bank.deliver(TAU, 4699), TAU)
    out = bank.deliver(TAU, 4700)
    assert out[2] == 0.0 and np.array_equal(np.delete(out, 2), np.delete(TAU, 2))
    assert bank.deliver(TAU, 100000)[2] == 0.0
    assert list(bank.health(4699)) == [ActuatorHealth.HEALTHY] * 4
    assert bank.health(4700)[2] == ActuatorHealth.FAILED


def test_partial_scaling_and_limit() -> None:
    bank = ActuatorBank(4, DT, [ActuatorFault(1, 0.0, "partial", effectiveness=0.5, torque_limit_nm=1.5),
                                ActuatorFault(3, 0.0, "partial", effectiveness=0.25)])
    out = bank.deliver(TAU, 0)
    assert out[1] == -1.5  # 0.5 * -4 = -2, limited to -1.5
    assert out[3] == -1.5  # 0.25 * -6
    assert out[0] == 3.0 and out[2] == 5.0
    assert bank.deliver(np.array([0.0, 2.0, 0.0, 0.0]), 0)[1] == 1.0  # inside the limit: scaled only
    assert list(bank.health(0)) == [0, 1, 0, 1]


def test_faults_compose_and_full_dominates() -> None:
    faults = [ActuatorFault(0, 0.01, "partial", effectiveness=0.5), ActuatorFault(0, 0.02, "partial",
              effectiveness=0.5, torque_limit_nm=0.6), ActuatorFault(0, 0.03, "full")]
    bank = ActuatorBank(4, DT, faults)
    assert bank.onset_steps() == [(10, 0), (20, 0), (30, 0)]
    assert [bank.deliver(TAU, k)[0] for k in (9, 10, 20, 30)] == [3.0, 1.5, 0.6, 0.0]
    assert [int(bank.health(k)[0]) for k in (9, 10, 20, 30)] == [0, 1, 1, 2]


def test_actuator_saturation_on_every_joint() -> None:
    bank = ActuatorBank(4, DT, torque_limits_nm=np.array([1.0, 2.0, 10.0, 10.0]))
    assert np.array_equal(bank.deliver(TAU, 0), np.array([1.0, -2.0, 5.0, -6.0]))


def test_deliver_returns_new_array() -> None:
    bank = ActuatorBank(4, DT)
    out = bank.deliver(TAU, 0)
    out[0] = 99.0
    assert TAU[0] == 3.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"joint": -1, "time_s": 0.0, "kind": "full"}, "joint"),
        ({"joint": 0, "time_s": -1.0, "kind": "full"}, "time_s"),
        ({"joint": 0, "time_s": math.nan, "kind": "full"}, "time_s"),
        ({"joint": 0, "time_s": 0.0, "kind": "stuck"}, "kind"),
        ({"joint": 0, "time_s": 0.0, "kind": "partial", "effectiveness": 1.5}, "effectiveness"),
        ({"joint": 0, "time_s": 0.0, "kind": "partial", "torque_limit_nm": -1.0}, "torque_limit_nm"),
    ],
)
def test_fault_validation(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        ActuatorFault(**kwargs)


def test_bank_validation() -> None:
    with pytest.raises(ValueError, match="out of range"):
        ActuatorBank(4, DT, [ActuatorFault(4, 0.0, "full")])
    with pytest.raises(ValueError, match="dt_s"):
        ActuatorBank(4, 0.0)
    with pytest.raises(ValueError, match="torque_limits_nm"):
        ActuatorBank(4, DT, torque_limits_nm=np.array([1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="tau_cmd"):
        ActuatorBank(4, DT).deliver(np.zeros(3), 0)


def test_brake_law() -> None:
    brake = BrakeModel(viscous_nms_per_rad=50.0, max_torque_nm=100.0)
    assert np.array_equal(brake.torque(np.array([0.0, 1.0, -1.0, 3.0, -3.0])),
                          np.array([0.0, -50.0, 50.0, -100.0, 100.0]))
    default = BrakeModel()
    assert default.viscous_nms_per_rad * default.lock_speed_rad_s == pytest.approx(default.max_torque_nm)
    for name in ("viscous_nms_per_rad", "max_torque_nm", "lock_speed_rad_s"):
        with pytest.raises(ValueError, match=name):
            BrakeModel(**{name: 0.0})


def test_exact_sensor_copies() -> None:
    sensor = SensorModel().make()
    q, qd = np.array([0.1, 0.2]), np.array([-1.0, 2.0])
    qm, qdm = sensor.measure(q, qd)
    assert np.array_equal(qm, q) and np.array_equal(qdm, qd)
    assert qm is not q and qdm is not qd


def test_noisy_sensor_seeded_and_quantised() -> None:
    model = SensorModel(position_noise_std_rad=1e-3, velocity_noise_std_rad_s=1e-2,
                        position_quantum_rad=1e-4, seed=7)
    q, qd = np.full(2000, 0.5), np.zeros(2000)
    a, b = model.make().measure(q, qd), model.make().measure(q, qd)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert np.allclose(a[0] / 1e-4, np.round(a[0] / 1e-4), atol=1e-6, rtol=0)
    # 2000 samples: sample std within 10 % of the true std (about 4.5 standard errors)
    assert np.std(a[0] - q) == pytest.approx(1e-3, rel=0.1)
    assert np.std(a[1]) == pytest.approx(1e-2, rel=0.1)
    other = SensorModel(velocity_noise_std_rad_s=1e-2, seed=8).make().measure(q, qd)
    assert not np.array_equal(other[1], a[1])
    with pytest.raises(ValueError, match="position_noise_std_rad"):
        SensorModel(position_noise_std_rad=-1.0)
