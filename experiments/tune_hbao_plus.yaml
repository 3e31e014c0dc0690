# yaml-language-server: $schema=../schemas/experiment.schema.json
# Tuning HBAO+ for its presets (docs/methods.md, "hbao_plus"): `aobench tune tune_hbao_plus --method
# hbao_plus` searches the direction and step counts (1..16), the SDK's Bias, SmallScaleAO, LargeScaleAO and
# PowerExponent over their documented ranges, the radius clamp and the deinterleaving on tune_hbao's four
# training views, held out atrium and foliage, budgets 5, 10 and 20 ms (NSGA-II). Objective `rmse`, the
# experiment's definition: HBAO+ estimates an obscurance with no exact AO definition (no native reference),
# and its weights and power exponent are its own calibration, which the search fits to the reference
# (`rmse_calibrated` would leave the power free, since its remap undoes it).
name: tune_hbao_plus
description: HBAO+-style AO tuned against the experiment's reference for 5, 10 and 20 ms presets
scenes:
  - {name: sphere_on_plane, cameras: [main], resolution: [128, 96]}
  - {name: bunny, resolution: [128, 96]}
  - {name: cluttered, cameras: [main], resolution: [128, 96]}
  - {name: thin, cameras: [main], resolution: [128, 96]}
  - {name: atrium, cameras: [nave], resolution: [128, 96]}
  - {name: foliage, cameras: [main], resolution: [128, 96]}
ao: {radius: 1.0, falloff: linear, weighting: uniform}
reference: {target_stderr: 0.005, max_spp: 2048}
methods: [hbao_plus]
timing: {warmup: 1, repeats: 3, max_repeats: 10}
output: ../results
tune:
  params:
    directions: {low: 1, high: 16}
    steps: {low: 1, high: 16}
    bias: {}
    small_scale_ao: {}
    large_scale_ao: {}
    power_exponent: {}
    max_radius_px: {}
    deinterleave: [true, false]
  objective: rmse
  budgets_ms: [5, 10, 20]
  train: [sphere_on_plane, bunny, cluttered, thin]
  test: [atrium, foliage]
  trials: 40
  seed: 0
