# yaml-language-server: $schema=../schemas/experiment.schema.json
# Tuning naive SSAO for its presets (README "Built-in methods"): `aobench tune tune_ssao --method ssao` searches
# the kernel size (1..64), the kernel, the noise tile, the range check, the texel-plane test and the depth
# bias (0..0.5, scene units: R is 1 here) on tune_hbao's four training views, held out atrium and foliage,
# budgets 5, 10 and 20 ms (NSGA-II). Objective `rmse`, the experiment's definition: SSAO estimates an
# obscurance with no exact AO definition, so there is no native reference (`rmse_native` is NaN), and a
# preset is judged by the error a user sees, calibration included (not `rmse_calibrated`, which a remap
# after the method would need).
name: tune_ssao
description: SSAO tuned against the experiment's reference for 5, 10 and 20 ms presets
scenes:
  - {name: sphere_on_plane, cameras: [main], resolution: [128, 96]}
  - {name: bunny, resolution: [128, 96]}
  - {name: cluttered, cameras: [main], resolution: [128, 96]}
  - {name: thin, cameras: [main], resolution: [128, 96]}
  - {name: atrium, cameras: [nave], resolution: [128, 96]}
  - {name: foliage, cameras: [main], resolution: [128, 96]}
ao: {radius: 1.0, falloff: linear, weighting: uniform}
reference: {target_stderr: 0.005, max_spp: 2048}
methods: [ssao]
timing: {warmup: 1, repeats: 3, max_repeats: 10}
output: ../results
tune:
  params:
    samples: {low: 1, high: 64}
    kernel: [hemisphere, sphere]
    noise: [none, 4x4]
    range_check: [true, false]
    texel_plane: [true, false]
    bias: {low: 0.0, high: 0.5}
  objective: rmse
  budgets_ms: [5, 10, 20]
  train: [sphere_on_plane, bunny, cluttered, thin]
  test: [atrium, foliage]
  trials: 40
  seed: 0
