# The paper's Fig. 6 case (leg2_phi2 fails at 4.7 s, then leg1_phi2 at 6.5 s, gain set I, 1 % model
# error) with the generalized-momentum detector: the residual lives in the active pair's coordinates,
# and each failure is isolated by matching it against the actuators' signatures (docs/DECISIONS.md).
name: parallel_observer
description: Five-bar, leg2_phi2 fails at 4.7 s and leg1_phi2 at 6.5 s, gain set I, 1 % model error, momentum-observer detection.
robot:
  kind: fivebar
  base_separation_m: 0.5
  leg2_elbow: 1
controller:
  gains: I
  model_error: {inertia: 0.01, com: 0.01}
faults:
  - {joint: leg2_phi2, time_s: 4.7, kind: full}
  - {joint: leg1_phi2, time_s: 6.5, kind: full}
detection: {method: momentum}
recovery: {strategy: failure_point, emergency_s: 0.1, recovery_s: 0.5}
