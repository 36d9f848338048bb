"""A tiny model trained in seconds scores a clear OOD shift above chance."""

from __future__ import annotations

import numpy as np

from detectors import augment, bvae, optflow
from detectors.data import encode_jpeg, generate_run
from detectors.metrics import auroc


def _jpegs(frames):
    return [encode_jpeg(f) for f in frames]


def test_tiny_bvae_separates_overexposed_frames():
    genes = {"size": 12, "interpolation": "bilinear", "color": "gray"}
    train = np.concatenate([bvae.preprocess(f, genes) for s in (0, 1) for f in _jpegs(generate_run(s, 0, 40, 0))])
    import torch

    torch.manual_seed(0)
    enc, dec = bvae.build_modules(genes)
    rng = np.random.default_rng(0)

    def batches():
        idx = rng.permutation(len(train))
        return [train[idx[i: i + 16]] for i in range(0, len(train), 16)]

    # A small beta keeps a tiny, briefly trained model from collapsing to the prior (seeds 0-2 give
    # AUROC 0.90-1.0 here; with beta = 2.32 and this budget the latents collapse and it is near chance).
    hist = bvae.train(enc, dec, batches, epochs=8, seed=0, lr=3e-4, beta=0.1)
    assert hist[-1] < hist[0]
    test = generate_run(0, 3, 20, 0)
    ood = np.stack([augment.brightness(f, 0.9) for f in test])
    from detectors.backends import torch_runner

    run = torch_runner(enc)

    def scores(frames):
        return [float(bvae.latent_kl(*run(bvae.preprocess(f, genes))).sum()) for f in _jpegs(frames)]

    assert auroc(scores(test), scores(ood)) > 0.8


def test_tiny_flow_vae_separates_reversed_motion():
    """A clear shift in motion: the run played backwards (the ground flows towards the horizon)."""
    genes = {"size": "24x32", "interpolation": "area", "depth": 2}
    pre = optflow.Preprocessor(genes)

    def stacks(frames, scale):
        st = optflow.FlowStacker(2, scale)
        out = [st(pre(f)) for f in _jpegs(frames)]
        return out[2:]

    # 60 frames a run: since the runs drive at a Duckiebot's speed (benchmark v6) 40 give AUROC 0.64
    train_frames = [generate_run(s, 0, 60, 0) for s in (0, 1)]
    raw = optflow.FlowStacker(2)
    flows = [raw.raw_flow(pre(f)) for f in _jpegs(train_frames[0])][1:]
    scale = float(np.percentile(np.abs(np.stack(flows)), 99.5))
    data = [s for fr in train_frames for s in stacks(fr, scale)]
    h = np.concatenate([d[0] for d in data])
    v = np.concatenate([d[1] for d in data])
    import torch

    torch.manual_seed(0)
    pairs = [optflow.build_modules(genes) for _ in range(2)]
    rng = np.random.default_rng(0)

    def batches():
        idx = rng.permutation(len(h))
        return [(h[idx[i: i + 16]], v[idx[i: i + 16]]) for i in range(0, len(h), 16)]

    hist = optflow.train(pairs, batches, epochs=12, seed=0)
    assert hist[-1] < hist[0]
    from detectors.backends import torch_runner

    eh, ev = torch_runner(pairs[0][0]), torch_runner(pairs[1][0])
    test = generate_run(2, 3, 24, 0)
    backwards = test[::-1]

    def scores(frames):
        return [optflow.score(eh(a), ev(b)) for a, b in stacks(frames, scale)]

    assert auroc(scores(test), scores(backwards)) > 0.7   # 0.97 with this seed; chance is 0.5


def test_free_bits_leave_small_kls_unpenalised_and_settings_are_checked():
    import pytest
    import torch

    from detectors.training import TrainSettings
    from rtsim.errors import InputError

    genes = {"size": 8, "interpolation": "bilinear", "color": "gray"}
    x = np.random.default_rng(0).uniform(size=(16, 1, 8, 8)).astype(np.float32)

    def run(**kw):
        torch.manual_seed(0)
        enc, dec = bvae.build_modules(genes, n_latent=4)
        return bvae.train(enc, dec, lambda: [x], epochs=1, seed=0, **kw)[0]

    # one step from the same weights: the loss with free bits is BCE + beta * sum(max(KL_j, 50)),
    # and every latent's KL is far below 50 nats at initialisation
    base, fb = run(beta=1.0, warmup=0.0), run(beta=1.0, warmup=0.0, free_bits=50.0)
    assert fb > base and abs((fb - base) - (4 * 50.0 - (base - run(beta=0.0, warmup=0.0)))) < 1.0
    with pytest.raises(InputError, match="free_bits"):
        TrainSettings(free_bits=-1.0).check()
    with pytest.raises(InputError, match="kl_warmup"):
        TrainSettings(kl_warmup=1.5).check()
