"""Execution-time models from a profile, for scenarios' ``ms: {profile: PATH, stage: NAME}``."""

from __future__ import annotations

import threading
from pathlib import Path

from rtsim.errors import InputError
from rtsim.profiles.fit import fit_best
from rtsim.profiles.io import Profile, load_profile
from rtsim.timemodels import Empirical, TimeModel

MODELS = ("empirical", "fitted")

_lock = threading.Lock()
# resolved path -> (mtime_ns, size, Profile); a file edited on disk is read again.
_profiles: dict[Path, tuple[int, int, Profile]] = {}
_fits: dict[tuple[Path, int, str, str], object] = {}
# (resolved path, mtime_ns, stage, column) -> the stage's samples (each caller gets a copy)
_samples: dict[tuple[Path, int, str, str], object] = {}


def cached_profile(path: str | Path) -> Profile:
    """The profile at ``path``, loaded once (again only if the file changed)."""
    p = Path(path)
    if not p.exists():
        raise InputError("profile file not found", file=p)
    key = p.resolve()
    st = key.stat()
    with _lock:
        hit = _profiles.get(key)
        if hit is not None and hit[0] == st.st_mtime_ns and hit[1] == st.st_size:
            return hit[2]
    prof = load_profile(key)
    with _lock:
        _profiles[key] = (st.st_mtime_ns, st.st_size, prof)
    return prof


def clear_cache() -> None:
    with _lock:
        _profiles.clear()
        _fits.clear()
        _samples.clear()


def time_model_for(path: str | Path, stage: str, model: str = "empirical", column: str = "wall_ms",
                   order: str = "random") -> TimeModel:
    """The execution-time model of one stage of a profile.

    ``empirical`` resamples the measured samples (``order: sequence``: replays them in frame order);
    ``fitted`` is the family that :func:`fit_best` chose. The loaded profile (and each fit) is cached per file, until the file changes.
    """
    if model not in MODELS:
        raise InputError(f"model must be one of {', '.join(MODELS)}, got {model!r}", file=path, field="model")
    prof = cached_profile(path)
    key = (prof.path.resolve(), _profiles[prof.path.resolve()][0], stage, column)
    with _lock:
        samples = _samples.get(key)
    if samples is None:  # a sweep builds the same stage's model for every point
        samples = prof.stage_samples(stage, column)
        with _lock:
            _samples[key] = samples
    samples = samples.copy()
    if model == "empirical":
        return Empirical(samples, order=order)
    with _lock:
        fit = _fits.get(key)
    if fit is None:
        try:
            fit = fit_best(samples, field=f"{stage}.{column}")
        except InputError as exc:
            raise InputError(exc.reason, file=prof.path, field=exc.field) from None
        with _lock:
            _fits[key] = fit
    return fit.time_model()
