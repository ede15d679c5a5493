# Paper Fig. 5, gain set II (30, 299, 990): phi3 fails at 4.7 s, detected 200 ms later, braked and
# locked, recovery polynomial back to the failure point A' over 0.5 s, then the 3-link robot follows
# the original end-effector path (the rest of the path delayed by 0.8 s).
name: serial_paper_gain2
description: Planar 4R, phi3 fails at 4.7 s, gain set II, 1 % model error, failure_point recovery.
robot:
  kind: serial
controller:
  gains: II
  model_error: {inertia: 0.01, com: 0.01}
faults:
  - {joint: phi3, time_s: 4.7, kind: full}
detection: {method: latency, latency_s: 0.2}
recovery: {strategy: failure_point, emergency_s: 0.1, recovery_s: 0.5}
