#!/usr/bin/env python3
"""Writes the fixtures of crates/ipsf-restore/tests/all/restore.rs and the PSNR the
reference BM3D implementation reaches on them.

Run from the repository root, in a virtual environment with numpy, scipy,
scikit-image and bm3d (CI does not run this; the files are committed):

    python3 -m venv /tmp/v && /tmp/v/bin/pip install numpy scipy scikit-image bm3d
    IPSF=target/release/ipsf /tmp/v/bin/python tools/bm3d_golden.py

Images: 160 x 160 centre crops of scikit-image's `camera` (CC0) and
`astronaut` (NASA, public domain; converted to grey with rgb2gray), on the
[0, 1] scale. For each image `NAME`:

- `NAME_sharp.npy`: the crop;
- `NAME_noisy.npy`: the crop plus white Gaussian noise, sigma 0.05
  (numpy default_rng seed 7): the denoiser's case;
- `NAME_capture.npy`: the 224 x 224 region around the crop blurred with
  the focus-sweep IPSF of radius 12 px (`ipsf kernel --radius 12`,
  written as `k_R12.npy`; convolution with reflected edges), cropped to
  the 160 x 160 crop, plus noise sigma 0.01 (seed 8): the deconvolution's
  case (the capture has real content past its edge, like a photograph).

Colour: `astronaut_rgb_sharp.npy` and `astronaut_rgb_capture.npy`, the
same construction on a 128 x 128 colour crop of `astronaut` (H x W x 3,
each channel blurred by the same kernel, independent noise sigma 0.01,
seed 9), for the pipeline's colour test (no reference PSNR).

`golden.csv` holds, per image, the PSNR (peak 1, on the whole crop for
the denoiser, with a 16 px border cropped for the deconvolution) of the
reference implementation's `bm3d.bm3d` (default profile) on the noisy
image and of its `bm3d.bm3d_deblurring` on the capture (mirrored by 32 px
before, cropped after: the reference filters periodically), and the
package version.
"""
import csv
import os
import subprocess
import sys
from importlib.metadata import version

import bm3d
import numpy as np
from scipy import ndimage
from skimage import color, data

# bm3d 4.0.3 (through bm4d) calls numpy.trapz, which NumPy 2 renamed.
if not hasattr(np, "trapz"):
    np.trapz = np.trapezoid

OUT = "crates/ipsf-restore/tests/data/bm3d"
IPSF = os.environ.get("IPSF", "target/release/ipsf")
N, MARGIN, BORDER, PAD = 160, 32, 16, 32


def psnr(x, ref, border=0):
    x = np.clip(x, 0, 1)
    if border:
        x, ref = x[border:-border, border:-border], ref[border:-border, border:-border]
    return 10 * np.log10(1.0 / np.mean((x - ref) ** 2))


def main():
    os.makedirs(OUT, exist_ok=True)
    kpath = f"{OUT}/k_R12.npy"
    subprocess.run([IPSF, "kernel", "--radius", "12", "--out", kpath], check=True)
    k = np.load(kpath).astype(np.float64)
    images = {
        "camera": data.camera() / 255.0,
        "astronaut": color.rgb2gray(data.astronaut()),
    }
    rows = []
    for name, im in images.items():
        h, w = im.shape
        y0, x0 = (h - N) // 2, (w - N) // 2
        big = im[y0 - MARGIN:y0 + N + MARGIN, x0 - MARGIN:x0 + N + MARGIN]
        sharp = big[MARGIN:-MARGIN, MARGIN:-MARGIN].astype(np.float32)
        noisy = (sharp + np.random.default_rng(7).normal(0, 0.05, sharp.shape)).astype(np.float32)
        blurred = ndimage.convolve(big, k, mode="reflect")[MARGIN:-MARGIN, MARGIN:-MARGIN]
        capture = (blurred + np.random.default_rng(8).normal(0, 0.01, sharp.shape)).astype(np.float32)
        np.save(f"{OUT}/{name}_sharp.npy", sharp)
        np.save(f"{OUT}/{name}_noisy.npy", noisy)
        np.save(f"{OUT}/{name}_capture.npy", capture)
        den = bm3d.bm3d(noisy.astype(np.float64), 0.05)
        # The reference filters periodically: it gets the capture mirrored
        # by PAD px on each side (M x N x 1, as the package's demo passes
        # it), and its result is cropped back.
        ext = np.pad(capture.astype(np.float64), PAD, mode="symmetric")
        deb = np.squeeze(bm3d.bm3d_deblurring(ext[..., None], 0.01, k))[PAD:-PAD, PAD:-PAD]
        rows.append({
            "image": name,
            "psnr_noisy": f"{psnr(noisy, sharp):.3f}",
            "psnr_reference_bm3d": f"{psnr(den, sharp):.3f}",
            "psnr_capture": f"{psnr(capture, sharp, BORDER):.3f}",
            "psnr_reference_bm3d_deblurring": f"{psnr(np.squeeze(deb), sharp, BORDER):.3f}",
            "reference": f"bm3d {version('bm3d')}",
        })
        print(rows[-1], file=sys.stderr)
    rgb = data.astronaut() / 255.0
    n = 128
    h, w = rgb.shape[:2]
    y0, x0 = (h - n) // 2, (w - n) // 2
    big = rgb[y0 - MARGIN:y0 + n + MARGIN, x0 - MARGIN:x0 + n + MARGIN]
    sharp = big[MARGIN:-MARGIN, MARGIN:-MARGIN].astype(np.float32)
    blurred = np.stack([ndimage.convolve(big[..., c], k, mode="reflect")
                        for c in range(3)], axis=-1)[MARGIN:-MARGIN, MARGIN:-MARGIN]
    capture = (blurred + np.random.default_rng(9).normal(0, 0.01, blurred.shape)).astype(np.float32)
    np.save(f"{OUT}/astronaut_rgb_sharp.npy", sharp)
    np.save(f"{OUT}/astronaut_rgb_capture.npy", capture)
    with open(f"{OUT}/golden.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)


if __name__ == "__main__":
    main()
