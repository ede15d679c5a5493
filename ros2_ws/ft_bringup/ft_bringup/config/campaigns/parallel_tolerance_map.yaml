# Tolerance map of the five-bar (gain set I, 1 % model error): one full failure of each of its four
# actuators at every onset from 0.25 s to 9.75 s in steps of 0.25 s, detected after 200 ms (the
# paper's setting). 4 x 39 = 156 runs.
name: parallel_tolerance_map
description: Five-bar, one full actuator failure of each joint at each onset (0.25 s steps), gain set I, 1 % model error, 200 ms detection.
base: parallel_paper
set: ["faults=[{joint: leg2_phi2, time_s: 4.7, kind: full}]"]
axes:
  faults.0.joint: [leg1_phi1, leg1_phi2, leg2_phi1, leg2_phi2]
  faults.0.time_s: {start: 0.25, stop: 9.75, step: 0.25}
  detection.method: [latency]
