# Paper Fig. 6, gain set I (15, 74, 120): the five-bar's dependent joint leg2_phi2 fails at 4.7 s
# (detected 200 ms later, its weight in W set to 0, recovery polynomial back to the failure point A'
# over 0.5 s), then the independent joint leg1_phi2 fails at 6.5 s (the paper gives no time;
# docs/PARALLEL.md): weight 0 and the active set switches to {leg1_phi1, leg2_phi1}. Each recovery
# delays the rest of the path by 0.8 s. Base separation and leg 2 elbow branch: docs/PARALLEL.md.
name: parallel_paper
description: Five-bar, leg2_phi2 fails at 4.7 s and leg1_phi2 at 6.5 s, gain set I, 1 % model error, failure_point recovery.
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
detection: {method: latency, latency_s: 0.2}
recovery: {strategy: failure_point, emergency_s: 0.1, recovery_s: 0.5}
