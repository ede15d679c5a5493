# The paper's serial 4R (section 4), no failure: the 4-5-6 motion over 10 s, gain set I.
name: serial_nominal
description: Planar 4R, 4-5-6 joint motion over 10 s, no failure, 1 % model error, gain set I.
robot:
  kind: serial
controller:
  gains: I
  model_error: {inertia: 0.01, com: 0.01}
