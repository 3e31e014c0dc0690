# yaml-language-server: $schema=../schemas/experiment.schema.json
# Tuning the visibility-bitmask AO for its presets (README "Built-in methods"): `aobench tune tune_vbao --method
# vbao` searches the slice and step counts (1..16), the radius clamp, the thickness (0.05..10 R, log scale)
# and the jitter on tune_hbao's four training views, held out atrium and foliage, budgets 5, 10 and 20 ms
# (NSGA-II). Objective `rmse_native`: vbao estimates the experiment's weighting but no falloff, so its own
# quantity here is the uniform AO without falloff; scored against the linear falloff, the search would reward
# a thickness or radius clamp that imitates a falloff the method does not model, and the presets would
# change with the experiment's falloff. Its `weighting` follows the definition and is not searched.
name: tune_vbao
description: VBAO tuned against its own (uniform, no falloff) reference for 5, 10 and 20 ms presets
scenes:
  - {name: sphere_on_plane, cameras: [main], resolution: [128, 96]}
  - {name: bunny, resolution: [128, 96]}
  - {name: cluttered, cameras: [main], resolution: [128, 96]}
  - {name: thin, cameras: [main], resolution: [128, 96]}
  - {name: atrium, cameras: [nave], resolution: [128, 96]}
  - {name: foliage, cameras: [main], resolution: [128, 96]}
ao: {radius: 1.0, falloff: linear, weighting: uniform}
reference: {target_stderr: 0.005, max_spp: 2048}
methods: [vbao]
timing: {warmup: 1, repeats: 3, max_repeats: 10}
output: ../results
tune:
  params:
    slices: {low: 1, high: 16}
    steps: {low: 1, high: 16}
    max_radius_px: {}
    thickness: {low: 0.05, high: 10.0, log: true}
    jitter: [none, hash, interleaved4x4]
  objective: rmse_native
  budgets_ms: [5, 10, 20]
  train: [sphere_on_plane, bunny, cluttered, thin]
  test: [atrium, foliage]
  trials: 40
  seed: 0
