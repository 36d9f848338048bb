"""How much the generated ground moves per frame at an optical-flow size, and how much of it the
detector's Farneback (detectors/optflow.py FARNEBACK) recovers.

    python benchmarks/of_egomotion.py --size 120x160                   # the generator as it is
    python benchmarks/of_egomotion.py --size 120x160 --speed 24 34     # the runs' speeds before v6

The true flow is exact: `data.ground_flow` maps each pixel through the two camera poses' ground-plane
homographies; it is resampled to the detector's crop (resize to 1.25x, centre crop) and scaled to its
pixels. Farneback runs on the detector's own preprocessing (`optflow.Preprocessor`, bilinear) of the
same two frames. Pairs: every scene and run, frames 10 and 110 (40 pairs); ground pixels only.
A second check shifts one preprocessed frame vertically by known amounts.
"""

from __future__ import annotations

import argparse

import numpy as np

from detectors import data, optflow
from detectors.genes import of_hw


def _to_crop(flow: np.ndarray, h: int, w: int) -> np.ndarray:
    """640x480 flow -> the detector's HxW crop, in crop pixels."""
    bh, bw = int(round(h * optflow.CROP_MARGIN)), int(round(w * optflow.CROP_MARGIN))
    scale = bw / data.WIDTH
    y0, x0 = (bh - h) // 2, (bw - w) // 2
    rows = np.clip(((np.arange(h) + y0 + 0.5) / scale - 0.5).round().astype(int), 0, data.HEIGHT - 1)
    cols = np.clip(((np.arange(w) + x0 + 0.5) / scale - 0.5).round().astype(int), 0, data.WIDTH - 1)
    return flow[np.ix_(rows, cols)] * scale


def measure(size: str, frames: tuple[int, ...] = (10, 110), seed: int = 0) -> dict:
    import cv2

    h, w = of_hw(size)
    pre = optflow.Preprocessor({"size": size, "interpolation": "bilinear", "depth": 6})
    true, fb = [], []
    for scene in range(data.N_SCENES):
        for run in range(data.N_RUNS):
            for i in frames:
                true.append(_to_crop(data.ground_flow(scene, run, i, seed), h, w))
                a, b = (pre(data.encode_jpeg(f)) for f in data.generate_run(scene, run, 2, seed, start=i))
                fb.append(cv2.calcOpticalFlowFarneback(a, b, None, **optflow.FARNEBACK))
    true_a, fb_a = np.array(true), np.array(fb)
    mag = np.hypot(true_a[..., 0], true_a[..., 1])
    ground = ~np.isnan(mag)
    rows = {}
    for r in sorted({int(h * f) for f in (0.4, 0.6, 0.7, 0.8, 0.9)} | {h - 1}):
        rows[r] = {"true_abs_median": float(np.nanmedian(mag[:, r])), "true_abs_max": float(np.nanmax(mag[:, r])),
                   "true_v_median": float(np.nanmedian(true_a[:, r, :, 1])),
                   "farneback_v_median": float(np.median(fb_a[:, r, :, 1]))}
    tv, fv = true_a[..., 1][ground], fb_a[..., 1][ground]
    recovery = {}
    for lo, hi in ((0, 2), (2, 4), (4, 6), (6, 8), (8, 12), (12, 40)):
        sel = (tv >= lo) & (tv < hi)
        if sel.sum() > 100:
            recovery[f"{lo}-{hi}"] = float(np.median(fv[sel] / tv[sel]))
    return {"size": size, "speed_cm_s": list(data.SPEED_CM_S), "rows": rows,
            "max_row_true_abs": float(np.nanmax(mag)),
            "ground_share_above_6px": float((mag[ground] > 6).mean()),
            "p99_5_abs_component": {"true": float(np.nanpercentile(np.abs(true_a[ground]), 99.5)),
                                    "farneback": float(np.percentile(np.abs(fb_a), 99.5))},
            "farneback_over_true_v_median": recovery}


def shift_recovery(size: str, shifts_px: tuple[float, ...] = (2.5, 5.0, 6.25, 7.5, 10.0)) -> dict:
    """Median Farneback v (lower half) for a frame moved down by a known shift (crop pixels)."""
    import cv2

    h, w = of_hw(size)
    pre = optflow.Preprocessor({"size": size, "interpolation": "bilinear", "depth": 6})
    frame = data.generate_run(2, 3, 1, 0)[0]
    k = data.HEIGHT / (h * optflow.CROP_MARGIN)       # 640x480 pixels per crop pixel
    out = {}
    for s in shifts_px:
        m = np.float32([[1, 0, 0], [0, 1, s * k]])
        moved = cv2.warpAffine(frame, m, (data.WIDTH, data.HEIGHT), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REFLECT)
        a, b = pre(data.encode_jpeg(frame)), pre(data.encode_jpeg(moved))
        out[s] = float(np.median(cv2.calcOpticalFlowFarneback(a, b, None, **optflow.FARNEBACK)[h // 2:, :, 1]))
    return out


def main() -> None:
    import json

    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="120x160")
    ap.add_argument("--speed", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                    help="override the runs' speed range (cm/s), e.g. 24 34 for the generator before v6")
    args = ap.parse_args()
    if args.speed is not None:
        data.SPEED_CM_S = tuple(args.speed)
    res = measure(args.size)
    res["shift_recovery"] = shift_recovery(args.size)
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
