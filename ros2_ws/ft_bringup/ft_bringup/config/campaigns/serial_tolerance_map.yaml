# Tolerance map of the serial 4R arm (gain set I, 1 % model error): every joint failing at every
# onset from 0.25 s to 9.75 s in steps of 0.25 s, per detection setting. 4 x 39 x 2 = 312 runs.
# The detection method is an axis too; add a method here when the detector offers more than one.
name: serial_tolerance_map
description: Planar 4R, one full actuator failure of each joint at each onset (0.25 s steps), gain set I, 1 % model error, detected after 20 ms or 200 ms.
base: serial_paper_gain1
axes:
  faults.0.joint: [phi1, phi2, phi3, phi4]
  faults.0.time_s: {start: 0.25, stop: 9.75, step: 0.25}
  detection.method: [latency]
  detection.latency_s: [0.02, 0.2]
