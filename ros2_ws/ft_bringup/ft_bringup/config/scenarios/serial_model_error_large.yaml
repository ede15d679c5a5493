# Paper Fig. 7: 5 % centre-of-mass and 10 % inertia error; the paper reports that the reconfigured
# serial robot cannot finish the task. Gain set I.
name: serial_model_error_large
description: Planar 4R, phi3 fails at 4.7 s, 5 % CoM and 10 % inertia model error, gain set I.
robot:
  kind: serial
controller:
  gains: I
  model_error: {inertia: 0.10, com: 0.05}
faults:
  - {joint: phi3, time_s: 4.7, kind: full}
detection: {method: latency, latency_s: 0.2}
recovery: {strategy: failure_point, emergency_s: 0.1, recovery_s: 0.5}
