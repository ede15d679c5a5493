# The paper's Fig. 5 case (phi3 fails at 4.7 s, gain set II, 1 % model error) with the
# generalized-momentum detector instead of the 200 ms oracle: the supervisor finds and isolates the
# failure from the measured joint states and its own commands (docs/DECISIONS.md), then brakes and
# locks phi3 and, once the brake holds, blends onto the moving path with the locked arm without first
# stopping (recovery.strategy: track; docs/DECISIONS.md, "Serial recovery without a stop").
name: serial_observer_gain2
description: Planar 4R, phi3 fails at 4.7 s, gain set II, 1 % model error, momentum-observer detection.
robot:
  kind: serial
controller:
  gains: II
  model_error: {inertia: 0.01, com: 0.01}
faults:
  - {joint: phi3, time_s: 4.7, kind: full}
detection: {method: momentum}
recovery: {strategy: track, emergency_s: 0.1, recovery_s: 0.5}
