# A one-point study of the optical-flow detector's Mono-ST on its real stages: the stage profile
# measured again (paced at the point's rate), one real run, and the point simulated twice (on the
# profile, and on the stage times the live run took).
name: tiny-stages
platform: x86-dev-ros
run: {duration_s: 3, warmup_s: 0.5, seed: 1}
repeats: 1
reprofile: {frames: 20, warmup: 2, paced: true}
malloc: steady  # the study starts itself again with glibc's thresholds fixed; its profiles and runs inherit them
configurations:
  - name: of S mono-st
    scenario: ../../../../scenarios/paper/of/rpi-cpu/S-f32-mono-st-keep-last.yaml
    set: [distro=jazzy, "meta.live={detector: of, precision: f32, frames: 8}"]
    rates: [40]
