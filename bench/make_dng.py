#!/usr/bin/env python3
"""Writes a large Bayer DNG of a blurred scene for timing `ipsf deblur` on a
raw file (bench/deblur_dng.sh). Needs numpy, scipy and tifffile.

    python3 bench/make_dng.py OUT.dng [WIDTH HEIGHT]     (default 6000 x 4000, 24 MP)

The scene is dead-leaves-like discs of random colour, blurred by the static
IPSF of R = 8 px (k(r) ~ 1/r - 1/R), with Poisson-Gaussian noise (full well
8000 e-, read noise 0.003) and a clipped bright patch, stored as a 14-bit
RGGB mosaic (black 512, white 16383, as-shot neutral 0.5 1 0.7). The
timing needs a realistic file, not exact content.
"""
import sys

import numpy as np
import tifffile
from scipy.signal import fftconvolve

out = sys.argv[1]
w, h = (int(sys.argv[2]), int(sys.argv[3])) if len(sys.argv) > 3 else (6000, 4000)
rng = np.random.default_rng(1)
# Discs on a coarse grid (fast to draw at 24 MP), upsampled.
small = np.zeros((h // 4, w // 4, 3), np.float32)
yy, xx = np.mgrid[0 : h // 4, 0 : w // 4]
for _ in range(3000):
    cy, cx, r = rng.uniform(0, h // 4), rng.uniform(0, w // 4), rng.uniform(2, 40)
    m = (yy - cy) ** 2 + (xx - cx) ** 2 < r * r
    small[m] = rng.uniform(0.05, 0.9, 3)
rgb = np.repeat(np.repeat(small, 4, 0), 4, 1)[:h, :w]
rgb[h // 3 : h // 3 + 200, w // 3 : w // 3 + 300] = 2.0  # clipped in the raw data
R = 8.0
n = 2 * int(R) + 1
ky, kx = np.mgrid[-int(R) : int(R) + 1, -int(R) : int(R) + 1]
rr = np.maximum(np.hypot(ky, kx), 0.5)
k = np.where(rr < R, 1.0 / rr - 1.0 / R, 0.0)
k /= k.sum()
neutral = np.array([0.5, 1.0, 0.7])
wb = (1.0 / neutral) / (1.0 / neutral).min()
cfa = np.array([[0, 1], [1, 2]])  # RGGB
colour = cfa[np.arange(h)[:, None] % 2, np.arange(w)[None, :] % 2]
mosaic = np.zeros((h, w), np.float64)
for c in range(3):
    blurred = fftconvolve(rgb[..., c], k, mode="same")
    mosaic[colour == c] = (blurred / wb[c])[colour == c]
full_well, read = 8000.0, 0.003
mosaic = rng.poisson(np.clip(mosaic, 0, None) * full_well) / full_well + rng.normal(0, read, mosaic.shape)
black, white = 512, 16383
raw = np.clip(np.round(black + mosaic * (white - black)), 0, white).astype(np.uint16)
tags = [
    (271, "s", 0, "ipsf", True),
    (272, "s", 0, "bench", True),
    (50706, "B", 4, (1, 4, 0, 0), True),
    (50707, "B", 4, (1, 1, 0, 0), True),
    (50708, "s", 0, "ipsf bench", True),
    (33421, "H", 2, (2, 2), True),
    (33422, "B", 4, (0, 1, 1, 2), True),
    (50713, "H", 2, (1, 1), True),
    (50714, "H", 1, black, True),
    (50717, "H", 1, white, True),
    (50728, "2I", 3, tuple(v for x in neutral for v in (int(x * 10000), 10000)), True),
    (50721, "2i", 9, tuple(v for i in range(9) for v in ((10000 if i % 4 == 0 else 0), 10000)), True),
    (50778, "H", 1, 21, True),
]
tifffile.imwrite(out, raw, photometric=32803, extratags=tags, metadata=None)
print(f"wrote {out}: {w} x {h} RGGB 14-bit")
