# The paper's force-redundant five-bar (section 4), no failure: the 4-5-6 motion of the active set
# {leg1_phi1, leg1_phi2} (120 -> 60 deg, -90 -> -30 deg) over 10 s, gain set I, 1 % model error; the
# no-failure reference of Fig. 6. Base separation and leg 2 elbow branch: docs/PARALLEL.md.
name: parallel_nominal
description: Five-bar, 4-5-6 motion of leg1_phi1/leg1_phi2 over 10 s, no failure, 1 % model error, gain set I.
robot:
  kind: fivebar
  base_separation_m: 0.5
  leg2_elbow: 1
controller:
  gains: I
  model_error: {inertia: 0.01, com: 0.01}
