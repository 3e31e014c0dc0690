# yaml-language-server: $schema=../schemas/experiment.schema.json
# Tuning Alchemy AO for its presets (README "Built-in methods"): `aobench tune tune_alchemy --method alchemy`
# searches the disk samples (1..64), the bias beta (0..0.1), the intensity sigma and contrast k (0.25..4) and
# the radius clamp on tune_hbao's four training views, held out atrium and foliage, budgets 5, 10 and 20 ms
# (NSGA-II); epsilon stays at its default (it only guards a division). Objective `rmse`, the experiment's
# definition: Alchemy estimates an obscurance with no exact AO definition (no native reference), and its sigma
# and k are its own calibration, which the search fits to the reference (`rmse_calibrated` would leave them
# free, since its remap undoes them).
name: tune_alchemy
description: Alchemy AO tuned against the experiment's reference for 5, 10 and 20 ms presets
scenes:
  - {name: sphere_on_plane, cameras: [main], resolution: [128, 96]}
  - {name: bunny, resolution: [128, 96]}
  - {name: cluttered, cameras: [main], resolution: [128, 96]}
  - {name: thin, cameras: [main], resolution: [128, 96]}
  - {name: atrium, cameras: [nave], resolution: [128, 96]}
  - {name: foliage, cameras: [main], resolution: [128, 96]}
ao: {radius: 1.0, falloff: linear, weighting: uniform}
reference: {target_stderr: 0.005, max_spp: 2048}
methods: [alchemy]
timing: {warmup: 1, repeats: 3, max_repeats: 10}
output: ../results
tune:
  params:
    samples: {low: 1, high: 64}
    beta: {low: 0.0, high: 0.1}
    sigma: {low: 0.25, high: 4.0}
    k: {low: 0.25, high: 4.0}
    max_radius_px: {}
  objective: rmse
  budgets_ms: [5, 10, 20]
  train: [sphere_on_plane, bunny, cluttered, thin]
  test: [atrium, foliage]
  trials: 40
  seed: 0
