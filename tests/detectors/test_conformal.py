"""Known answers computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from detectors.bvae import cusum_from_logm, episode_log_martingales, latent_kl
from detectors.conformal import CusumMartingale, cusum_scores, icp_pvalue, log_power_martingale
from detectors.metrics import auroc, harmonic_mean


def test_icp_pvalue_counts_calibration_scores_at_or_above():
    cal = np.array([1.0, 2.0, 3.0, 4.0])
    assert icp_pvalue(cal, 0.5) == 1.0       # all four >= 0.5
    assert icp_pvalue(cal, 2.0) == 0.75      # 2, 3, 4
    assert icp_pvalue(cal, 3.5) == 0.25      # 4
    assert icp_pvalue(cal, 9.0) == 0.25      # none, floored at 1/N


def test_power_martingale_single_epsilon():
    # eps = 0.5: prod 0.5 * p^-0.5 over p = 0.25, 0.5 -> (0.5 * 2) * (0.5 * sqrt 2) = sqrt(2) / 2
    assert math.exp(log_power_martingale([0.25, 0.5], epsilons=np.array([0.5]))) == pytest.approx(math.sqrt(2) / 2)


def test_power_martingale_sums_over_epsilons():
    # p = 0.25 once; eps 0.5 -> 0.5 * 0.25^-0.5 = 1; eps 0.25 -> 0.25 * 0.25^-0.75 = 0.25 * 2.828427 = 0.707107
    got = math.exp(log_power_martingale([0.25], epsilons=np.array([0.5, 0.25])))
    assert got == pytest.approx(1.0 + 0.25 * 0.25 ** -0.75)
    assert got == pytest.approx(1.7071068, rel=1e-6)


def test_cusum_by_hand():
    # log M per step: eps 0.5 and window 2. p = 1, 0.25, 0.25
    # step 1: 0.5 * 1 = 0.5 -> log = -0.693147; S = max(0, -0.693 - 0.1) = 0
    # step 2: window (1, 0.25): 0.5 * 1 * 0.5 * 2 = 0.5 -> log = -0.693; S = 0
    # step 3: window (0.25, 0.25): (0.5 * 2)^2 = 1 -> log 0; S = max(0, 0 - 0.1) = 0
    eps = np.array([0.5])
    assert list(cusum_scores([1.0, 0.25, 0.25], 0.1, window=2, epsilons=eps)) == [0.0, 0.0, 0.0]
    # p = 0.01 twice, decay 1: step 1: 0.5 * 10 = 5 -> log 5 = 1.609438; S = 0.609438
    # step 2: 25 -> log 25 = 3.218876; S = 0.609438 + 3.218876 - 1 = 2.828314
    got = cusum_scores([0.01, 0.01], 1.0, window=2, epsilons=eps)
    assert got == pytest.approx([math.log(5) - 1, 2 * math.log(5) + math.log(5) - 2])


def test_streaming_and_batch_cusum_agree():
    rng = np.random.default_rng(0)
    cal = rng.exponential(1.0, 200)
    kls = rng.exponential(1.5, 60)
    cm = CusumMartingale(cal, decay=2.0)
    stream = [cm.update(k) for k in kls]
    ps = np.array([icp_pvalue(np.sort(cal), k) for k in kls])
    assert np.allclose(stream, cusum_from_logm(episode_log_martingales(ps), 2.0))


def test_latent_kl_of_the_prior_is_zero():
    assert latent_kl(np.zeros((1, 3)), np.ones((1, 3)) - 1e-6) == pytest.approx(np.zeros((1, 3)), abs=1e-9)
    # mu = 1, sigma^2 = 1: 0.5 * (1 + 1 - 0 - 1) = 0.5
    assert latent_kl(np.ones((1, 1)), np.ones((1, 1)) - 1e-6)[0, 0] == pytest.approx(0.5)


def test_auroc_and_harmonic_mean():
    assert auroc([0, 1], [2, 3]) == 1.0
    assert auroc([0, 1], [0, 1]) == 0.5
    assert harmonic_mean([0.5, 1.0]) == pytest.approx(2 / 3)
    assert harmonic_mean([0.0, 1.0]) == 0.0


def test_two_sided_pvalue_by_hand():
    from detectors.optflow import two_sided_pvalue

    cal = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])      # N = 9
    # 3.5: 3 calibration KLs at or below, 6 at or above -> 2 * (3 + 1) / 10
    assert two_sided_pvalue(cal, 3.5) == pytest.approx(0.8)
    # below every calibration KL: 2 * (0 + 1) / 10; above every one: the same
    assert two_sided_pvalue(cal, 0.1) == pytest.approx(0.2)
    assert two_sided_pvalue(cal, 50.0) == pytest.approx(0.2)
    # the median: capped at 1
    assert two_sided_pvalue(cal, 5.0) == pytest.approx(1.0)


def test_of_scorer_flags_both_tails():
    from detectors.optflow import Calibration, Scorer, gaussian_kl

    rng = np.random.default_rng(0)
    cal = Calibration(np.sort(rng.normal(30.0, 3.0, 500)))
    scorer = Scorer(cal)

    def enc(mu):                       # one encoder's (mu, logvar) whose KL is mu^2 / 2
        return np.array([[mu]]), np.array([[0.0]])

    typical = scorer(enc(np.sqrt(60.0)), enc(0.0))       # KL 30, the calibration median
    assert scorer.last_kl == pytest.approx(gaussian_kl(*enc(np.sqrt(60.0)))) == pytest.approx(30.0)
    low = scorer(enc(np.sqrt(10.0)), enc(0.0))      # KL 5: nearer the prior than any calibration frame
    high = scorer(enc(np.sqrt(100.0)), enc(0.0))    # KL 50: further than any
    assert typical < 0.5 < low and high > 0.5
    assert low == pytest.approx(high)
