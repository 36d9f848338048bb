# A detector beside a CPU hog on one core: the detector's process is SCHED_FIFO (priority 50, as a
# monitor under PREEMPT_RT would be); switch it to `policy: other` to see the hog stretch it.
name: fifo-hog
platform: {cores: 1}
distro: humble
run: {duration_s: 2.0, warmup_s: 0.2, seed: 5}
sources:
  - {name: camera, topic: /image, rate_hz: 40, bytes: 1024}
processes:
  - name: detector
    executor: {kind: single_threaded}
    policy: fifo
    priority: 50
    nodes:
      - name: detector
        callbacks:
          - name: on_image
            subscribe: /image
            work: [{ms: {dist: constant, value: 5}, gil: false}]
            publish: [{topic: /ood/score, bytes: 8}]
  - name: hog
    executor: {kind: single_threaded}
    nodes:
      - name: mapper
        callbacks:
          - name: tick
            timer_ms: 20
            work: [{ms: {dist: constant, value: 11}, gil: false}]
topics:
  /image: {depth: 1}
chains:
  - {name: e2e, from: /image, to: detector/on_image}
