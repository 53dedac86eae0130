#!/usr/bin/env python3
"""Writes the JPEG files that crates/ipsf-core/tests/all/jpeg.rs reads, and
what Pillow (libjpeg) decodes them to.

Run from the repository root (needs numpy and Pillow; CI does not run this,
the files are committed):

    python3 tools/jpeg_fixtures.py

The first images are made of flat 8 x 8 blocks (one level per block,
aligned to the JPEG block grid), written at quality 100 without chroma
subsampling, so every block is a DC coefficient only and any conforming
decoder gives back the same levels; the `colour_*` ones are photograph-like
at quality 90 with chroma subsampling. `NAME.expected.npy` holds Pillow's
decoded levels (uint8, (H, W) or (H, W, 3)).
"""
import pathlib

import numpy as np
from PIL import Image

OUT = pathlib.Path("crates/ipsf-core/tests/data/jpeg")
OUT.mkdir(parents=True, exist_ok=True)

rng = np.random.default_rng(13)
blocks = rng.integers(0, 256, size=(3, 5), dtype=np.uint8)
grey = np.kron(blocks, np.ones((8, 8), dtype=np.uint8))
Image.fromarray(grey, mode="L").save(OUT / "grey.jpg", quality=100)
np.save(OUT / "grey.expected.npy", np.asarray(Image.open(OUT / "grey.jpg")))

cblocks = rng.integers(0, 256, size=(3, 5, 3), dtype=np.uint8)
colour = np.kron(cblocks, np.ones((8, 8, 1), dtype=np.uint8))
Image.fromarray(colour, mode="RGB").save(OUT / "colour.jpg", quality=100, subsampling=0)
np.save(OUT / "colour.expected.npy", np.asarray(Image.open(OUT / "colour.jpg")))

# A progressive file of a smooth ramp (decoders may differ by one level).
y, x = np.mgrid[0:32, 0:48]
ramp = ((x * 5 + y * 3) % 256).astype(np.uint8)
Image.fromarray(ramp, mode="L").save(OUT / "ramp_progressive.jpg", quality=95, progressive=True)
np.save(OUT / "ramp_progressive.expected.npy", np.asarray(Image.open(OUT / "ramp_progressive.jpg")))
# Photograph-like colour (smooth colour waves and noise) at quality 90 with
# chroma 4:2:0, 4:2:2 and 4:4:4, odd sizes (partial blocks and MCUs at the
# right and bottom edges), one with restart intervals: what libjpeg-turbo
# (islow IDCT, fancy upsampling, its YCbCr conversion) decodes them to.
y, x = np.mgrid[0:53, 0:77]
wave = np.stack([128 + 100 * np.sin(x / 7.0) * np.cos(y / 11.0),
                 128 + 90 * np.cos((x + y) / 9.0), 120 + 80 * np.sin(y / 5.0)], -1)
photo = np.clip(wave + rng.normal(0, 12, wave.shape), 0, 255).astype(np.uint8)
for name, sub, extra in (("colour_420", 2, {}), ("colour_422", 1, {}),
                         ("colour_444", 0, {}), ("colour_420_restarts", 2, {"restart_marker_blocks": 3})):
    Image.fromarray(photo, mode="RGB").save(OUT / f"{name}.jpg", quality=90, subsampling=sub,
                                            **extra)
    np.save(OUT / f"{name}.expected.npy", np.asarray(Image.open(OUT / f"{name}.jpg")))
import PIL
print("Pillow", PIL.__version__, "wrote", sorted(p.name for p in OUT.iterdir()))
