# yaml-language-server: $schema=../schemas/experiment.schema.json
# Tuning GTAO for its presets (README "Built-in methods"): `aobench tune tune_gtao --method gtao` searches the
# slice and step counts (narrowed to 1..16: no budget here admits more), the radius clamp, the falloff range,
# the thickness heuristic and the jitter on tune_hbao's four training views, held out atrium and foliage, with
# budgets of 5, 10 and 20 ms (NSGA-II), the bands the presets are chosen from. Objective `rmse_native`: GTAO
# estimates the cosine-weighted AO without falloff, not this experiment's uniform, linear one, and a preset
# should say how well GTAO reaches its own quantity for its time; scored against the experiment's definition
# the search would reward settings that bend the estimate towards another quantity (a falloff range standing
# in for the linear falloff) and the choice would change with the experiment's definition. The views and
# references are the default experiment's (which runs GTAO, so its native references are stored too).
name: tune_gtao
description: GTAO tuned against its own (cosine, no falloff) reference for 5, 10 and 20 ms presets
scenes:
  - {name: sphere_on_plane, cameras: [main], resolution: [128, 96]}
  - {name: bunny, resolution: [128, 96]}
  - {name: cluttered, cameras: [main], resolution: [128, 96]}
  - {name: thin, cameras: [main], resolution: [128, 96]}
  - {name: atrium, cameras: [nave], resolution: [128, 96]}
  - {name: foliage, cameras: [main], resolution: [128, 96]}
ao: {radius: 1.0, falloff: linear, weighting: uniform}
reference: {target_stderr: 0.005, max_spp: 2048}
methods: [gtao]
timing: {warmup: 1, repeats: 3, max_repeats: 10}
output: ../results
tune:
  params:
    slices: {low: 1, high: 16}
    steps: {low: 1, high: 16}
    max_radius_px: {}
    falloff_range: {}
    thickness: {}
    jitter: [none, hash, interleaved4x4]
  objective: rmse_native
  budgets_ms: [5, 10, 20]
  train: [sphere_on_plane, bunny, cluttered, thin]
  test: [atrium, foliage]
  trials: 40
  seed: 0
