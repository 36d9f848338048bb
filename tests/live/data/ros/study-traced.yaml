# The one-point study of the two-callback scenario with every live run recorded by ros2_tracing too.
name: tiny-traced
platform: x86-dev-ros
run: {duration_s: 2, warmup_s: 0.5, seed: 1}
repeats: 1
ros2_tracing: true
configurations:
  - {name: two callbacks, scenario: two-callback.yaml, rates: [50]}
