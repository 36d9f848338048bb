"""Fitted execution-time models: choose among four families by likelihood, report goodness of fit.

Candidates (parameters in the parametrisation of :mod:`rtsim.timemodels`):

- ``lognormal``: mean, std, loc   (3 free parameters)
- ``gamma``: mean, std, loc       (3)
- ``weibull``: shape, scale, loc  (3)
- ``shifted_exponential``: loc, mean  (2)

The shift ``loc`` is the lower bound of the times (the work every frame does). For the three-parameter
families it is found by maximising the profile likelihood over ``0 <= loc < min(x)``, with the other
parameters fitted by scipy for each ``loc``. The upper end is kept a little below the smallest sample,
since the likelihood of these families can grow without bound as ``loc`` reaches it. The family with
the lowest AIC wins. The Kolmogorov-Smirnov p-values use parameters estimated from the same samples,
so they are optimistic; compare candidates by AIC and read the KS statistic as a distance.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from rtsim.errors import InputError
from rtsim.timemodels import Gamma, LogNormal, ShiftedExponential, TimeModel, Weibull

CANDIDATES = ("lognormal", "gamma", "weibull", "shifted_exponential")
#: The fewest samples a fit is attempted on.
MIN_SAMPLES = 8


@dataclass(frozen=True)
class Candidate:
    """One family fitted to the samples."""

    dist: str
    params: dict[str, float]
    loglik: float
    aic: float
    ks_stat: float
    ks_pvalue: float
    n_params: int

    def time_model(self) -> TimeModel:
        return _MODELS[self.dist](**self.params)


@dataclass(frozen=True)
class FitResult:
    """The best candidate (lowest AIC) and every candidate that could be fitted."""

    dist: str                     # the best candidate's family; its numbers are read from ``candidates``
    n: int
    candidates: dict[str, Candidate] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)

    @property
    def best(self) -> Candidate:
        return self.candidates[self.dist]

    @property
    def params(self) -> dict[str, float]:
        return self.best.params

    @property
    def loglik(self) -> float:
        return self.best.loglik

    @property
    def aic(self) -> float:
        return self.best.aic

    @property
    def ks_stat(self) -> float:
        return self.best.ks_stat

    @property
    def ks_pvalue(self) -> float:
        return self.best.ks_pvalue

    def time_model(self) -> TimeModel:
        return self.best.time_model()

    def as_dict(self) -> dict:
        return {
            "dist": self.dist, "params": self.params, "loglik": self.loglik, "aic": self.aic,
            "ks_stat": self.ks_stat, "ks_pvalue": self.ks_pvalue, "n": self.n,
            "candidates": {
                name: {"params": c.params, "loglik": c.loglik, "aic": c.aic, "ks_stat": c.ks_stat,
                       "ks_pvalue": c.ks_pvalue}
                for name, c in self.candidates.items()
            },
            "failed": self.failed,
        }


_MODELS = {"lognormal": LogNormal, "gamma": Gamma, "weibull": Weibull, "shifted_exponential": ShiftedExponential}


def _frozen(dist: str, raw: tuple[float, ...]):
    from scipy import stats

    if dist == "lognormal":
        return stats.lognorm(*raw)
    if dist == "gamma":
        return stats.gamma(*raw)
    if dist == "weibull":
        return stats.weibull_min(*raw)
    return stats.expon(*raw)


def _scipy_fit(dist: str, x: np.ndarray, loc: float) -> tuple[float, ...]:
    """(shape, loc, scale) of the family with the shift fixed at ``loc``."""
    from scipy import stats

    y = x - loc
    if dist == "lognormal":  # closed form given loc
        logs = np.log(y)
        return (float(logs.std()), loc, float(math.exp(logs.mean())))
    if dist == "gamma":
        a, _, scale = stats.gamma.fit(x, floc=loc)
        return (float(a), loc, float(scale))
    c, _, scale = stats.weibull_min.fit(x, floc=loc)
    return (float(c), loc, float(scale))


def _loglik(dist: str, raw: tuple[float, ...], x: np.ndarray) -> float:
    with np.errstate(all="ignore"):
        ll = float(np.sum(_frozen(dist, raw).logpdf(x)))
    return ll if math.isfinite(ll) else -math.inf


def _fit_shifted(dist: str, x: np.ndarray) -> tuple[float, ...]:
    """Maximise the profile likelihood over the shift."""
    from scipy.optimize import minimize_scalar

    xmin = float(x.min())
    spread = float(np.percentile(x, 10) - xmin)
    # Keep loc below the smallest sample by a margin tied to the spread of the lower tail.
    hi = xmin - max(spread * 0.05, xmin * 1e-4, 1e-9)
    if hi <= 0:
        return _scipy_fit(dist, x, 0.0)

    def neg(loc: float) -> float:
        try:
            return -_loglik(dist, _scipy_fit(dist, x, loc), x)
        except (ValueError, FloatingPointError, RuntimeError):
            return math.inf

    best_loc = 0.0
    best = neg(0.0)
    # A coarse grid first (the profile likelihood can be multimodal), then a bounded refinement.
    grid = np.linspace(0.0, hi, 9)
    vals = [neg(g) for g in grid]
    i = int(np.argmin(vals))
    if vals[i] < best:
        best, best_loc = vals[i], float(grid[i])
    lo_b, hi_b = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, len(grid) - 1)])
    if hi_b > lo_b:
        res = minimize_scalar(neg, bounds=(lo_b, hi_b), method="bounded", options={"xatol": hi * 1e-6 + 1e-12})
        if res.success and res.fun < best:
            best, best_loc = float(res.fun), float(res.x)
    return _scipy_fit(dist, x, best_loc)


def _to_params(dist: str, raw: tuple[float, ...]) -> dict[str, float]:
    shape, loc, scale = raw
    if dist == "lognormal":
        m = math.exp(math.log(scale) + shape**2 / 2)
        sd = math.sqrt(math.expm1(shape**2)) * m
        return {"mean": loc + m, "std": sd, "loc": loc}
    if dist == "gamma":
        return {"mean": loc + shape * scale, "std": math.sqrt(shape) * scale, "loc": loc}
    return {"shape": shape, "scale": scale, "loc": loc}


def _candidate(dist: str, x: np.ndarray) -> Candidate:
    from scipy import stats

    if dist == "shifted_exponential":
        loc = float(x.min())
        # Unbiased version of the MLE shift: the minimum overestimates the bound by scale / n.
        scale = float(x.mean() - loc)
        if scale <= 0:
            raise ValueError("all samples are equal")
        loc = max(0.0, loc - scale / len(x))
        scale = float(x.mean() - loc)
        raw: tuple[float, ...] = (loc, scale)
        params = {"loc": loc, "mean": loc + scale}
        k = 2
    else:
        raw = _fit_shifted(dist, x)
        params = _to_params(dist, raw)
        k = 3
    if not all(math.isfinite(v) for v in params.values()):
        raise ValueError(f"non-finite parameters {params}")
    ll = _loglik(dist, raw, x)
    if not math.isfinite(ll):
        raise ValueError("zero likelihood at the fitted parameters")
    with np.errstate(all="ignore"):
        ks = stats.kstest(x, _frozen(dist, raw).cdf)
    return Candidate(dist=dist, params={k_: float(v) for k_, v in params.items()}, loglik=ll,
                     aic=2 * k - 2 * ll, ks_stat=float(ks.statistic), ks_pvalue=float(ks.pvalue), n_params=k)


def fit_best(samples_ms, *, candidates: tuple[str, ...] = CANDIDATES, field: str = "samples") -> FitResult:
    """Fit every candidate family by maximum likelihood and return the one with the lowest AIC."""
    x = np.asarray(samples_ms, dtype=float).ravel()
    if x.size < MIN_SAMPLES:
        raise InputError(f"a fit needs at least {MIN_SAMPLES} samples, got {x.size}", field=field)
    if not np.all(np.isfinite(x)):
        raise InputError("samples contain NaN or infinite values", field=field)
    if np.any(x <= 0):
        raise InputError(f"samples must be positive to fit (smallest: {x.min():g})", field=field)
    if np.ptp(x) <= 1e-12 * abs(x.max()):
        raise InputError(f"all {x.size} samples are equal ({x[0]:g} ms): use a constant model", field=field)
    unknown = [c for c in candidates if c not in _MODELS]
    if unknown:
        raise InputError(f"unknown candidate(s) {', '.join(unknown)} (known: {', '.join(CANDIDATES)})",
                         field="candidates")
    fitted: dict[str, Candidate] = {}
    failed: dict[str, str] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for dist in candidates:
            try:
                cand = _candidate(dist, x)
                cand.time_model()  # the parameters must build a valid model
                fitted[dist] = cand
            except (ValueError, FloatingPointError, RuntimeError, ZeroDivisionError) as exc:
                failed[dist] = str(exc)
    if not fitted:
        raise InputError(f"no candidate could be fitted: {failed}", field=field)
    best = min(fitted.values(), key=lambda c: c.aic)
    return FitResult(dist=best.dist, n=int(x.size), candidates=fitted, failed=failed)
