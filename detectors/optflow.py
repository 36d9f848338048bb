"""The optical-flow OOD detector (Feng et al.; the paper's ReLU variant).

Per frame: decode, grayscale, resize (interpolation gene) to 1.25x the target size, centre crop to
the target HxW, CLAHE (clip 2.0, 8x8 tiles), sharpen the top third with a 3x3 kernel, Farneback flow
against the previous frame (pyr_scale 0.5, levels 1, winsize 15, iterations 1, poly_n 5,
poly_sigma 1.1), split into horizontal and vertical flow, stack the last ``depth`` flows per
direction. Two identical encoders (one per direction): 4 conv blocks 32/64/128/256, 5x5, stride 3
(last stride 1), BatchNorm, ReLU, one fully connected layer to 12 latents (mu and logvar). Score: KL
of the latents, summed over both encoders. The encoders are trained as VAEs with a mirrored decoder
(MSE + beta*KL) on flows of in-distribution runs.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from detectors.data import decode_jpeg
from detectors.genes import of_hw

N_LATENT = 12
BETA = 1.0
CHANNELS = (32, 64, 128, 256)
STRIDES = (3, 3, 3, 1)
CROP_MARGIN = 1.25
FARNEBACK = {"pyr_scale": 0.5, "levels": 1, "winsize": 15, "iterations": 1, "poly_n": 5,
             "poly_sigma": 1.1, "flags": 0}
SHARPEN = np.array([[0, -1, 0], [-1, 5, -1], [0, -1, 0]], np.float32)
FLOW_CLIP = 1.0   # normalised flows are clipped to +-1

_INTERP = {"nearest": 0, "bilinear": 1, "bicubic": 2, "area": 3}   # cv2 INTER_* codes


class Preprocessor:
    """of.preprocess: JPEG bytes -> uint8 (H, W) gray frame, contrast-equalised and sharpened."""

    def __init__(self, genes: dict):
        import cv2

        self.h, self.w = of_hw(genes["size"])
        self.interp = _INTERP[genes["interpolation"]]
        self.clahe = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8))

    def __call__(self, frame: bytes) -> np.ndarray:
        import cv2

        gray = cv2.cvtColor(decode_jpeg(frame), cv2.COLOR_BGR2GRAY)
        bh, bw = int(round(self.h * CROP_MARGIN)), int(round(self.w * CROP_MARGIN))
        big = cv2.resize(gray, (bw, bh), interpolation=self.interp)
        y0, x0 = (bh - self.h) // 2, (bw - self.w) // 2
        img = self.clahe.apply(np.ascontiguousarray(big[y0: y0 + self.h, x0: x0 + self.w]))
        top = self.h // 3
        img[:top] = cv2.filter2D(img[:top], -1, SHARPEN)
        return img


class FlowStacker:
    """of.flow: Farneback flow against the previous frame; returns (horizontal, vertical) stacks,
    float32 (1, depth, H, W) each, normalised by ``scale``. Until ``depth`` flows exist the stack is
    padded with zeros; ``ready`` says whether it is full."""

    def __init__(self, depth: int, scale: float = 1.0):
        self.depth = depth
        self.scale = float(scale)
        self.reset()

    def reset(self) -> None:
        self.prev: np.ndarray | None = None
        self.hs: deque[np.ndarray] = deque(maxlen=self.depth)
        self.vs: deque[np.ndarray] = deque(maxlen=self.depth)

    @property
    def ready(self) -> bool:
        return len(self.hs) == self.depth

    def raw_flow(self, img: np.ndarray) -> np.ndarray | None:
        import cv2

        prev, self.prev = self.prev, img
        if prev is None:
            return None
        return cv2.calcOpticalFlowFarneback(prev, img, None, **FARNEBACK)

    def __call__(self, img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        flow = self.raw_flow(img)
        if flow is not None:
            f = np.clip(flow / self.scale, -FLOW_CLIP, FLOW_CLIP)
            self.hs.append(f[..., 0])
            self.vs.append(f[..., 1])
        h, w = img.shape
        pad = [np.zeros((h, w), np.float32)] * (self.depth - len(self.hs))
        return (np.stack(pad + list(self.hs))[None].astype(np.float32),
                np.stack(pad + list(self.vs))[None].astype(np.float32))


def _conv_out(n: int, stride: int) -> int:
    return (n + 2 * 2 - 5) // stride + 1


def build_modules(genes: dict, n_latent: int = N_LATENT):
    """(encoder, decoder) for one flow direction."""
    import torch
    from torch import nn

    h, w = of_hw(genes["size"])
    depth = genes["depth"]
    shapes = [(h, w)]
    for s in STRIDES:
        shapes.append((_conv_out(shapes[-1][0], s), _conv_out(shapes[-1][1], s)))
    flat = CHANNELS[-1] * shapes[-1][0] * shapes[-1][1]

    class Encoder(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            layers: list[nn.Module] = []
            c = depth
            for ch, s in zip(CHANNELS, STRIDES, strict=True):
                layers += [nn.Conv2d(c, ch, 5, s, 2), nn.BatchNorm2d(ch), nn.ReLU()]
                c = ch
            self.conv = nn.Sequential(*layers)
            self.fc = nn.Linear(flat, 2 * n_latent)

        def forward(self, x):
            out = self.fc(torch.flatten(self.conv(x), 1))
            return out[:, :n_latent], out[:, n_latent:]

    class Decoder(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.fc = nn.Linear(n_latent, flat)
            chans = CHANNELS[::-1]
            self.blocks = nn.ModuleList(
                nn.Sequential(nn.Conv2d(a, b, 5, 1, 2), nn.BatchNorm2d(b), nn.ReLU())
                for a, b in zip(chans[:-1], chans[1:], strict=True))
            self.out = nn.Conv2d(chans[-1], depth, 5, 1, 2)
            self.targets = shapes[::-1][1:]   # 3 block targets, then the input size

        def forward(self, z):
            x = self.fc(z).view(-1, CHANNELS[-1], *shapes[-1])
            for block, t in zip(self.blocks, self.targets[:-1], strict=True):
                x = block(nn.functional.interpolate(x, size=t, mode="nearest"))
            x = nn.functional.interpolate(x, size=self.targets[-1], mode="nearest")
            return torch.tanh(self.out(x))

    return Encoder(), Decoder()


def gaussian_kl(mu: np.ndarray, logvar: np.ndarray) -> float:
    mu, logvar = np.asarray(mu, np.float64), np.asarray(logvar, np.float64)
    return float(0.5 * (mu ** 2 + np.exp(logvar) - logvar - 1.0).sum())


def score(enc_h: tuple[np.ndarray, np.ndarray], enc_v: tuple[np.ndarray, np.ndarray]) -> float:
    """The paper's statistic: KL of both encoders' latents, summed."""
    return gaussian_kl(*enc_h) + gaussian_kl(*enc_v)


@dataclass
class Calibration:
    """Sorted KLs of in-distribution calibration frames, for one precision."""
    kl: np.ndarray

    def to_json(self) -> dict:
        return {"kl": [float(x) for x in self.kl]}

    @classmethod
    def from_json(cls, d: dict) -> Calibration:
        return cls(kl=np.sort(np.asarray(d["kl"], float)))


def two_sided_pvalue(kl_sorted: np.ndarray, kl: float) -> float:
    """Conformal two-sided p-value of ``kl`` against the sorted calibration KLs:
    min(1, 2 min(#cal <= kl + 1, #cal >= kl + 1) / (N + 1))."""
    n = len(kl_sorted)
    below = int(np.searchsorted(kl_sorted, kl, side="right"))
    above = n - int(np.searchsorted(kl_sorted, kl, side="left"))
    return min(1.0, 2.0 * (min(below, above) + 1) / (n + 1))


class Scorer:
    """The of.score stage: (encode_h, encode_v) outputs -> OOD score in [0, 1) (1 - two-sided p)."""

    def __init__(self, cal: Calibration):
        if len(cal.kl) == 0:
            raise ValueError("an OF calibration needs at least one KL")
        self.cal = cal
        self.last_kl = float("nan")

    def __call__(self, enc_h: tuple[np.ndarray, np.ndarray], enc_v: tuple[np.ndarray, np.ndarray]) -> float:
        self.last_kl = score(enc_h, enc_v)
        return 1.0 - two_sided_pvalue(self.cal.kl, self.last_kl)


def placeholder_calibration() -> Calibration:
    """For untrained (profiling-only) models: same work per frame, meaningless scores."""
    return Calibration(kl=np.sort(np.random.default_rng(0).gamma(4.0, 8.0, 1000)))


def train(pairs: Sequence[tuple], batches: Callable[[], Sequence[tuple[np.ndarray, np.ndarray]]], epochs: int,
          beta: float = BETA, lr: float = 1e-3, seed: int = 0,
          progress: Callable[[float], None] | None = None, warmup: float = 0.0) -> list[float]:
    """Train the two VAEs: ``pairs`` = [(enc_h, dec_h), (enc_v, dec_v)]; ``batches()`` yields (h, v)
    float32 stacks (B, depth, H, W). Returns the mean loss per sample for each epoch."""
    import torch

    torch.manual_seed(seed)
    params = [p for enc, dec in pairs for p in (*enc.parameters(), *dec.parameters())]
    opt = torch.optim.Adam(params, lr=lr)
    gen = torch.Generator().manual_seed(seed)
    for enc, dec in pairs:
        enc.train()
        dec.train()
    history = []
    for epoch in range(epochs):
        # Optional KL warm-up (off by default here: with it the flow VAEs spread their latents so far
        # that rainy flows fall nearer the prior than clean ones, and the KL score inverts).
        beta_now = beta * min(1.0, (epoch + 1) / max(1.0, warmup * epochs))
        total, count = 0.0, 0
        for hb, vb in batches():
            loss = 0.0
            for (enc, dec), xb in zip(pairs, (hb, vb), strict=True):
                x = torch.from_numpy(xb)
                mu, logvar = enc(x)
                z = mu + torch.exp(0.5 * logvar) * torch.randn(mu.shape, generator=gen)
                rec = dec(z)
                mse = ((rec - x) ** 2).sum()
                kl = 0.5 * (mu.pow(2) + logvar.exp() - logvar - 1.0).sum()
                loss = loss + (mse + beta_now * kl) / len(x)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(hb)
            count += len(hb)
            if progress:
                progress(len(hb))
        history.append(total / max(count, 1))
    for enc, dec in pairs:
        enc.eval()
        dec.eval()
    return history
