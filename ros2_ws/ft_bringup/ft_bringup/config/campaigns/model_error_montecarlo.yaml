# Monte Carlo over the controller's model error: 200 seeded samples of the CoM-distance error
# (uniform +-5 %) and the inertia error (uniform +-10 %), serial arm, phi3 failing at 4.7 s and
# detected after 20 ms (the latency at which the 1 % case recovers, docs/RESULTS.md).
name: model_error_montecarlo
description: Planar 4R, phi3 fails at 4.7 s, 20 ms detection, gain set I; 200 samples of CoM (+-5 %) and inertia (+-10 %) model error.
base: serial_paper_gain1
set: [detection.latency_s=0.02]
samples:
  count: 200
  seed: 2026
  fields:
    controller.model_error.com: {uniform: [-0.05, 0.05]}
    controller.model_error.inertia: {uniform: [-0.1, 0.1]}
