# Paper section 5: gain set III (60, 1199, 7980) "may cause the system to become unstable".
name: serial_gain3
description: Planar 4R, phi3 fails at 4.7 s, gain set III, 1 % model error, failure_point recovery.
robot:
  kind: serial
controller:
  gains: III
  model_error: {inertia: 0.01, com: 0.01}
faults:
  - {joint: phi3, time_s: 4.7, kind: full}
detection: {method: latency, latency_s: 0.2}
recovery: {strategy: failure_point, emergency_s: 0.1, recovery_s: 0.5}
