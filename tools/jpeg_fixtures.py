#!/usr/bin/env python3
"""Writes the JPEG files that crates/ipsf-core/tests/all/jpeg.rs reads, and
what Pillow (libjpeg) decodes them to.

Run from the repository root (needs numpy and Pillow; CI does not run this,
the files are committed):

    python3 tools/jpeg_fixtures.py

The images are made of flat 8 x 8 blocks (one level per block, aligned to
the JPEG block grid), written at quality 100 without chroma subsampling,
so every block is a DC coefficient only and any conforming decoder gives
back the same levels; `NAME.expected.npy` holds Pillow's decoded levels
(uint8, (H, W) or (H, W, 3)).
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
import PIL
print("Pillow", PIL.__version__, "wrote", sorted(p.name for p in OUT.iterdir()))
