# Paper section 4 (text next to Fig. 6 and 7), gain set II (30, 299, 990), which the paper says may
# make the five-bar unstable: the same two failures as parallel_paper (leg2_phi2 at 4.7 s, leg1_phi2
# at 6.5 s, 200 ms detection, weight 0, active-set switch, failure_point recovery over 0.5 s).
# Base separation and leg 2 elbow branch: docs/PARALLEL.md.
name: parallel_gain2
description: Five-bar, leg2_phi2 fails at 4.7 s and leg1_phi2 at 6.5 s, gain set II, 1 % model error, failure_point recovery.
robot:
  kind: fivebar
  base_separation_m: 0.5
  leg2_elbow: 1
controller:
  gains: II
  model_error: {inertia: 0.01, com: 0.01}
faults:
  - {joint: leg2_phi2, time_s: 4.7, kind: full}
  - {joint: leg1_phi2, time_s: 6.5, kind: full}
detection: {method: latency, latency_s: 0.2}
recovery: {strategy: failure_point, emergency_s: 0.1, recovery_s: 0.5}
