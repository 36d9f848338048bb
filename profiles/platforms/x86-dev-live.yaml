name: x86-dev-live
description: this host as the rtsim live runner sees it (AMD EPYC)
cores: 2
cpu:
  model: AMD EPYC
  speed: 1.0
  reference: x86-dev
provenance:
  cores:
    kind: measured
    source: rtsim calibrate --cores [0, 1]
  cpu.speed:
    kind: measured
    source: this host is the reference x86-dev machine
  executor.wakeup_us:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: median notify-to-running
      of a threading.Condition waiter (rtsim calibrate on vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  executor.rclcpp_wait_us:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: live single-threaded
      executor: delivery to first callback minus wake-up and dispatch (rtsim calibrate
      on vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  executor.rclcpp_dispatch_us:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: live single-threaded
      executor: gap between callbacks of one window (rtsim calibrate on vm cores [0,
      1] at 2026-12-15T12:00:49+00:00)'
  executor.rclpy_wait_us:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: as rclcpp_wait_us (the
      live executors are Python for both) (rtsim calibrate on vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  executor.rclpy_dispatch_us:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: as rclcpp_dispatch_us
      (rtsim calibrate on vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  transport.inter_process:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: live pipe transport,
      one-way latency 64 B..1 MiB, linear fit; median of 3 rounds, which differed
      by up to 80 % at one size (rtsim calibrate on vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  transport.intra_process:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: live direct hand-over
      (buffer push + notify) (rtsim calibrate on vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  transport.serialize:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: publisher thread CPU
      time of a live pipe send, 64 B..1 MiB, linear fit; median of 3 rounds, which
      differed by up to 102 % at one size (rtsim calibrate on vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  scheduler.quantum_ms:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: median run length of
      two spinning processes sharing one core (rtsim calibrate on vm cores [0, 1]
      at 2026-12-15T12:00:49+00:00)'
  scheduler.sleeper_credit_ms:
    kind: derived
    source: 'kernel 6.18.44-fc-v1782 schedules with EEVDF (Linux >= 6.6): no sleeper
      credit'
  scheduler.runqueues:
    kind: derived
    source: 'Linux keeps one runqueue per CPU (kernel/sched/fair.c: select_task_rq_fair
      and select_idle_sibling place a waking task, newidle_balance / load_balance
      pull only tasks that can_migrate_task and not task_hot); re-simulating the live
      study with it: docs/executors.md, "Per-core runqueues"'
  scheduler.migration_cost_ms:
    kind: derived
    source: kernel default sysctl_sched_migration_cost = 500000 ns (kernel/sched/fair.c);
      not readable here (no debugfs), assumed unchanged
  scheduler.balance_interval_ms:
    kind: derived
    source: 'kernel/sched/topology.c sd_init: balance_interval = min_interval = 1
      ms per CPU of the domain (2 ms for these 2 CPUs sharing one L3), rounded up
      to one jiffy by get_sd_balance_interval; CONFIG_HZ=250 (/proc/config.gz of kernel
      6.18.44-fc-v1782): 4 ms'
  transport.receive:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: live pipe transport,
      the subscribing process''s receiver thread CPU time per message (wait, read,
      decode, hand-over), 64 B..1 MiB, linear fit; median of 3 rounds, which differed
      by up to 70 % at one size (rtsim calibrate on vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  scheduler.wakeup_granularity_ms:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: a process sleeping 5.0
      ms on a core where another spins ran 75.5 us (median, p90 81.6) after its timer,
      0.5 % later than 1 ms: a waking thread preempts at once (rtsim calibrate on
      vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  transport.receive_gil:
    kind: derived
    source: the live runner's receiver thread is Python code holding the interpreter
      lock (rtsim/live/transport.py, receive_loop)
  scheduler.slices_at_ticks:
    kind: derived
    source: HRTICK is off on kernel 6.18.44-fc-v1782 (bit 11 of sysctl_sched_features
      in /sys/kernel/debug/sched/debug), so a slice ends when a tick notices it; a
      perf sched trace of a live OF Chain-MT run shows two encoders sharing a core
      swap at 4 ms tick boundaries (docs/executors.md, "Placement under load")
  scheduler.cache_nice_tries:
    kind: derived
    source: 'kernel/sched/topology.c sd_init: 1 for CPUs sharing a last-level cache;
      measured effect (benchmarks/results/balance-latency.json): two spinning processes
      queued on one CPU beside an idle one are moved after a median 11.3 ms (22 of
      30 trials at 7.8-12.0 ms, the third tick); the model with it 10.0 ms, without
      2.0 ms'
  scheduler.idle_scan:
    kind: derived
    source: SIS_UTIL is on (sysctl_sched_features bit 15) and select_idle_sibling
      tries prev, recent_used_cpu, then a utilisation-limited scan; the stays of receive
      threads on a busy core in live OF Chain-MT at 57 Hz (130 of 143 a second) are
      this kernel's vCPU packing (scheduler.wake_pack), not the scan (utilisation
      0.54 there)
  scheduler.newidle:
    kind: derived
    source: 'NI_RANDOM is on (sysctl_sched_features bit 26; "sched/fair: Proportional
      newidle balance", in 6.18 and the stable kernels); measured effect: in perf
      sched traces of live OF Chain-MT at 141 and 129 Hz, a core going idle with a
      cold executor thread waiting on the other pulled it at once in 28 % and 2 %
      of those moments'
  scheduler.wake_pack:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: a reader woken by a writer
      alone on its busy CPU while another idles stayed on the writer''s CPU in this
      share of wake-ups, by the writer''s CPU share: 0.33: 100 %, 0.49: 99 %, 0.65:
      100 %, 0.67: 99 %, 0.70: 10 %, 0.75: 0 %, 0.99: 22 %; the kernel''s sched_vcpu_pack
      is 15 (rtsim calibrate on vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  transport.cold:
    kind: measured
    source: 'profiles/measurements/x86-dev-calibration.json: the live pipe transport
      with 3 ms between messages (the warm figures above) against longer pauses, median
      over [64, 16384, 65536] B of the ratios, 2 interleaved rounds of 40 messages:
      6 ms: receive x1.27, send x1.54, latency x1.27; 12 ms: receive x1.36, send x1.62,
      latency x1.50; 25 ms: receive x2.65, send x3.40, latency x2.91 (rtsim calibrate
      on vm cores [0, 1] at 2026-12-15T12:00:49+00:00)'
  transport.local_handover:
    kind: measured
    source: 'perf sched traces of live OF Chain-MT pinned on 2 cores (benchmarks/live_sched_trace.py
      at 48 and 104 Hz): the first encoder''s receive thread, pinned to the writer''s
      core, first ran 40-80 us after the publish (the writer serialises before it
      writes), and in frames where it preempted the writer its executor ran 34 us
      (p10-p90 26-42) after the hand-over, with no idle wake-up between (docs/executors.md,
      ''Hand-over on the writer''s core'')'
  scheduler.handover_next:
    kind: measured
    source: 'perf sched traces of live OF Chain-MT pinned on 2 cores at 48 Hz: once
      the receive thread had preempted the preprocessing writer on its core, the executor
      it woke ran next in 66 of 75 frames, before the writer (docs/executors.md, ''Hand-over
      on the writer''s core'')'
  scheduler.protect_writer_slice:
    kind: measured
    source: 'perf sched traces of live OF Chain-MT pinned on 2 cores: the receive
      thread woken by the preprocessing writer''s send on its core preempted it in
      75 of 134 frames at 48 Hz and 108 of 164 at 104 Hz, the writer having run 6.7
      ms (median) without a switch either way; the model: only after a base slice
      (1.4 ms) since the tick that renewed the writer''s request, 65 % of a 4 ms tick
      (docs/executors.md, ''Hand-over on the writer''s core'')'
executor:
  wakeup_us: 14.58
  rclcpp_wait_us: 21.32
  rclcpp_dispatch_us: 3.19
  rclpy_wait_us: 21.32
  rclpy_dispatch_us: 3.19
transport:
  inter_process:
    fixed_us: 33.439
    per_kib_us: 0.38619
  intra_process:
    fixed_us: 0.44
    per_kib_us: 0.0
  serialize:
    rclcpp:
      fixed_us: 15.748
      per_kib_us: 0.12716
    rclpy:
      fixed_us: 15.748
      per_kib_us: 0.12716
  deserialize: {}
  receive:
    fixed_us: 23.128
    per_kib_us: 0.22665
  receive_gil: true
  cold:
  - after_ms: 3.0
    receive: 1.0
    serialize: 1.0
    latency: 1.0
  - after_ms: 6.0
    receive: 1.272
    serialize: 1.543
    latency: 1.271
  - after_ms: 12.0
    receive: 1.363
    serialize: 1.616
    latency: 1.496
  - after_ms: 25.0
    receive: 2.647
    serialize: 3.404
    latency: 2.912
  local_handover: true
scheduler:
  quantum_ms: 3.972
  sleeper_credit_ms: 0.0
  runqueues: per_core
  migration_cost_ms: 0.5
  balance_interval_ms: 4.0
  wakeup_granularity_ms: 0.0
  slices_at_ticks: true
  cache_nice_tries: 1
  idle_scan: sis_util
  newidle: proportional
  wake_pack: 0.69
  handover_next: true
  protect_writer_slice: true
