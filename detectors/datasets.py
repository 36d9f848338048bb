"""The paper's splits of the (generated) Duckietown runs, with the augmentations applied.

- beta-VAE, as the paper's dataset commands build it (data/prep_dataset.sh in the CPS-NTU-Public
  repository): runs 0-1 of every scene train, run 2 calibrates (the 2:1 split by run, so calibration
  frames come from a run the model has not seen, as test frames do), run 3 tests. One factor varies at
  a time, as in the paper's separate rain and brightness copies: chunks of 10 frames alternate between
  in-distribution rain only (0..0.003) and brightness only (-0.5..0.5). For each OOD factor the test
  run is cut into episodes of ``EPISODE_FRAMES`` frames, half clean and half with only that factor at
  an OOD level (rain 0.004..0.01, or brightness outside -0.5..0.5), so the test set is 1:1. Validation
  episodes for the CUSUM decay sweep are made the same way from the calibration run.
- Optical flow: runs 0..2 train (first two thirds of each run) and calibrate (last third; by time, so
  calibration frames are not neighbours of training frames), all clean. For each factor (rain, snow)
  half the episodes of run 3 carry it at level 0.003.

Frames are kept as JPEG bytes, what the detector's first stage receives. Everything is seeded.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from detectors import augment
from detectors.data import N_RUNS, N_SCENES, encode_jpeg, generate_run
from rtsim.errors import InputError

EPISODE_FRAMES = 40
CACHE_VERSION = 6     # bump when the generator, the augmentations or the splits change
CHUNK_FRAMES = 10
BVAE_FACTORS = ("rain", "brightness")
OF_FACTORS = ("rain", "snow")
BRIGHTNESS_OOD = ((-0.9, -0.55), (0.55, 1.0))
# The optical flow's OOD episodes keep the steady 10 px fall: the paper's OF test commands give no
# --rain_speed (the script's default, 10 px) in their mode 1, while modes 2-3 of its video path redraw
# the drops every frame ("real"); with "real" motion of-S scores 0.579 / 0.605 (docs/detectors.md).
OF_TEST_MOTION = "steady"


@dataclass
class Episode:
    frames: list[bytes]
    ood: bool
    factor: str
    levels: dict[str, float] = field(default_factory=dict)


@dataclass
class Benchmark:
    detector: str
    train: list[list[bytes]]          # consecutive frames, one list per run segment
    calibration: list[list[bytes]]
    test: dict[str, list[Episode]]    # factor -> episodes
    calibration_levels: list[dict[str, np.ndarray]]   # per calibration segment: factor -> level per frame
    validation: dict[str, list[Episode]]               # for the decay sweep (beta-VAE only)
    frames_per_run: int
    seed: int

    def summary(self) -> dict:
        return {"detector": self.detector, "frames_per_run": self.frames_per_run, "seed": self.seed,
                "train_frames": sum(map(len, self.train)),
                "calibration_frames": sum(map(len, self.calibration)),
                "test_frames": {k: sum(len(e.frames) for e in v) for k, v in self.test.items()}}


def _jpegs(frames: np.ndarray) -> list[bytes]:
    return [encode_jpeg(f) for f in frames]


def _brightness_ood(rng: np.random.Generator) -> float:
    lo, hi = BRIGHTNESS_OOD[int(rng.integers(2))]
    return float(rng.uniform(lo, hi))


FrameSource = Callable[[int, int, int, int], np.ndarray]   # (scene, run, n_frames, seed) -> frames


def recordings_source(root: Path) -> FrameSource:
    """Real recordings instead of generated runs: ``root/scene<k>/run<r>`` is a folder of images or
    ``root/scene<k>/run<r>.<ext>`` a video (k = 0..4, r = 0..3). Each run must hold at least
    ``frames_per_run`` frames; the first ones are used."""
    from detectors.data import load_run

    root = Path(root)
    if not root.is_dir():
        raise InputError("recordings folder does not exist", file=root)

    def source(scene: int, run: int, n_frames: int, seed: int) -> np.ndarray:
        base = root / f"scene{scene}"
        candidates = [base / f"run{run}"] + sorted(base.glob(f"run{run}.*"))
        path = next((c for c in candidates if c.exists()), None)
        if path is None:
            raise InputError(f"no recording for scene {scene} run {run} (expected scene{scene}/run{run}/ "
                             "or a video scene{scene}/run{run}.*)", file=root)
        frames = load_run(path)
        if len(frames) < n_frames:
            raise InputError(f"has {len(frames)} frames, fewer than frames_per_run = {n_frames}", file=path)
        return frames[:n_frames]

    return source


def build_benchmark(detector: str, frames_per_run: int = 160, seed: int = 0,
                    scenes: tuple[int, ...] = tuple(range(N_SCENES)),
                    progress: Callable[[int], None] | None = None,
                    source: FrameSource = generate_run) -> Benchmark:
    """Augment and split the runs for ``detector`` ("bvae" or "of"); generated unless ``source``
    gives real recordings (see :func:`recordings_source`)."""
    if detector not in ("bvae", "of"):
        raise InputError(f"unknown detector {detector!r}", field="detector")
    if frames_per_run < 2 * EPISODE_FRAMES:
        raise InputError(f"frames_per_run must be at least {2 * EPISODE_FRAMES}, got {frames_per_run}",
                         field="frames_per_run")
    rng = np.random.default_rng([seed, 4242, 0 if detector == "bvae" else 1])
    n_train = (2 * frames_per_run) // 3       # optical flow: the 2:1 split of each run by time
    train, calib, cal_levels = [], [], []
    factors = BVAE_FACTORS if detector == "bvae" else OF_FACTORS
    test: dict[str, list[Episode]] = {f: [] for f in factors}
    validation: dict[str, list[Episode]] = {f: [] for f in factors}
    for scene in scenes:
        for run in range(N_RUNS - 1):
            clean = source(scene, run, frames_per_run, seed)
            if detector == "bvae":
                # The paper's dataset commands: runs 0-1 train, run 2 calibrates; one factor varies at a
                # time (its training and calibration sets are a rain copy and a brightness copy).
                levels_run = _one_factor_levels(rng, len(clean))
                jp = _jpegs(augment.augment_run(clean, rng, rain=levels_run["rain"],
                                                bright=levels_run["brightness"]))
                if run < N_RUNS - 2:
                    train.append(jp)
                else:
                    calib.append(jp)
                    cal_levels.append(levels_run)
                    # Validation episodes for the decay sweep: the calibration run, re-augmented.
                    for factor in factors:
                        for i in range(frames_per_run // EPISODE_FRAMES):
                            ep = clean[i * EPISODE_FRAMES: (i + 1) * EPISODE_FRAMES]
                            validation[factor].append(_bvae_episode(ep, rng, factor, (i + scene) % 2 == 1))
            else:
                jp = _jpegs(clean)
                train.append(jp[:n_train])
                calib.append(jp[n_train:])
                cal_levels.append({})
            if progress:
                progress(1)
        frames = source(scene, N_RUNS - 1, frames_per_run, seed)
        n_ep = frames_per_run // EPISODE_FRAMES
        for factor in factors:
            # Half of the episodes OOD; which half alternates with the scene so the split is 1:1.
            for i in range(n_ep):
                ood = (i + scene) % 2 == 1
                ep = frames[i * EPISODE_FRAMES: (i + 1) * EPISODE_FRAMES]
                if detector == "bvae":
                    test[factor].append(_bvae_episode(ep, rng, factor, ood))
                else:
                    levels = {factor: augment.OF_OOD_LEVEL if ood else 0.0}
                    if ood:
                        ep = augment.augment_run(ep, rng, motion=OF_TEST_MOTION, **{factor: augment.OF_OOD_LEVEL})
                    test[factor].append(Episode(_jpegs(ep), ood, factor, levels))
            if progress:
                progress(1)
    return Benchmark(detector, train, calib, test, cal_levels, validation, frames_per_run, seed)


def _one_factor_levels(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """Per frame in-distribution levels with one factor at a time: chunks of ``CHUNK_FRAMES`` frames
    alternate between rain only (0..RAIN_ID_MAX) and brightness only (BRIGHTNESS_ID_RANGE); which comes
    first is drawn."""
    rain, bright = np.zeros(n), np.zeros(n)
    first = int(rng.integers(2))
    for k, start in enumerate(range(0, n, CHUNK_FRAMES)):
        sl = slice(start, start + CHUNK_FRAMES)
        if (k + first) % 2 == 0:
            rain[sl] = rng.uniform(0.0, augment.RAIN_ID_MAX)
        else:
            bright[sl] = rng.uniform(*augment.BRIGHTNESS_ID_RANGE)
    return {"rain": rain, "brightness": bright}


def _bvae_episode(frames: np.ndarray, rng: np.random.Generator, factor: str, ood: bool) -> Episode:
    """A test or validation episode as the paper's test set has them: the clean frames, or (``ood``)
    the factor at an OOD level and nothing else."""
    rain = bright = 0.0
    if ood and factor == "rain":
        rain = float(rng.uniform(*augment.RAIN_OOD_RANGE))
    if ood and factor == "brightness":
        bright = _brightness_ood(rng)
    ep = augment.augment_run(frames, rng, rain=rain, bright=bright) if ood else frames
    return Episode(_jpegs(ep), ood, factor, {"rain": rain, "brightness": bright})


def benchmark_steps(detector: str, scenes: int = N_SCENES) -> int:
    """Number of progress steps :func:`build_benchmark` reports."""
    return scenes * ((N_RUNS - 1) + 2)


def cached_benchmark(detector: str, frames_per_run: int, seed: int, cache_dir: Path | None,
                     progress: Callable[[int], None] | None = None, scenes: int = N_SCENES,
                     recordings: Path | None = None) -> Benchmark:
    """:func:`build_benchmark`, kept as a pickle in ``cache_dir`` (when given) for the next call.
    The file name carries every argument and a version, so a stale file is never reused. Benchmarks
    built from real ``recordings`` are not cached."""
    if recordings is not None:
        return build_benchmark(detector, frames_per_run, seed, tuple(range(scenes)), progress,
                               recordings_source(recordings))
    if cache_dir is None:
        return build_benchmark(detector, frames_per_run, seed, tuple(range(scenes)), progress)
    import pickle

    cache_dir = Path(cache_dir)
    path = cache_dir / f"bench-{CACHE_VERSION}-{detector}-{frames_per_run}-{seed}-{scenes}.pkl"
    if path.is_file():
        with path.open("rb") as fh:
            return pickle.load(fh)
    bench = build_benchmark(detector, frames_per_run, seed, tuple(range(scenes)), progress)
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with tmp.open("wb") as fh:
        pickle.dump(bench, fh, protocol=pickle.HIGHEST_PROTOCOL)
    tmp.replace(path)
    return bench
