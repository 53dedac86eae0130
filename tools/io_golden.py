#!/usr/bin/env python3
"""Writes the .npy, PNG and TIFF golden files used by crates/ipsf-core/tests/all/io.rs.

Run from the repository root (needs numpy, Pillow and tifffile; CI does not
run this, the files are committed):

    python3 tools/io_golden.py

The files are written by numpy.save itself, so the tests check the Rust
reader against NumPy's writer and the Rust writer byte-for-byte against it.
"""
import pathlib

import numpy as np

OUT = pathlib.Path("crates/ipsf-core/tests/data")
OUT.mkdir(parents=True, exist_ok=True)

# Good files: the Rust writer must produce exactly these bytes.
np.save(OUT / "f64_2x3.npy",
        np.array([[1.0, -2.5, 0.125], [3.0, 1e-300, np.pi]], dtype="<f8"))
np.save(OUT / "f32_1x2x3.npy",
        np.array([[[0.0, 0.5, 1.0], [0.25, 0.75, -1.0]]], dtype="<f4"))
np.save(OUT / "f32_2x2.npy",
        np.array([[0.0, 0.25], [0.5, 1.0]], dtype="<f4"))

# Bad files: each must be refused with a specific message.
np.save(OUT / "bad_big_endian.npy", np.arange(6, dtype=">f8").reshape(2, 3))
np.save(OUT / "bad_fortran.npy",
        np.asfortranarray(np.arange(6, dtype="<f8").reshape(2, 3)))
np.save(OUT / "bad_int32.npy", np.arange(6, dtype="<i4").reshape(2, 3))
np.save(OUT / "bad_complex.npy", np.zeros((2, 2), dtype="<c16"))
np.save(OUT / "bad_rank4.npy", np.zeros((1, 2, 2, 3), dtype="<f4"))
np.save(OUT / "bad_4chan.npy", np.zeros((2, 2, 4), dtype="<f4"))
np.save(OUT / "f64_v2.npy", np.arange(4, dtype="<f8").reshape(2, 2),
        allow_pickle=False)
# Re-write the last one as format 2.0 (numpy.save only uses 2.0 when needed).
with open(OUT / "f64_v2.npy", "wb") as f:
    np.lib.format.write_array(f, np.arange(4, dtype="<f8").reshape(2, 2),
                              version=(2, 0))
print("numpy", np.__version__, "wrote", sorted(p.name for p in OUT.glob("*.npy")))

# Images written by other encoders (Pillow for PNG, tifffile for TIFF), to
# check the Rust readers' scaling against files the Rust writers did not
# make. Pixel (y, x) of channel c holds the value listed in the tests.
from PIL import Image as PILImage
import tifffile

g8 = np.array([[0, 1, 128], [254, 255, 7]], dtype=np.uint8)
PILImage.fromarray(g8, mode="L").save(OUT / "grey8_2x3.png")
rgba8 = np.zeros((2, 3, 4), dtype=np.uint8)
rgba8[..., 0] = g8
rgba8[..., 1] = 255 - g8
rgba8[..., 2] = 17
rgba8[..., 3] = 99  # alpha, dropped by the reader
PILImage.fromarray(rgba8, mode="RGBA").save(OUT / "rgba8_2x3.png")
g16 = np.array([[0, 1, 32768], [65534, 65535, 1000]], dtype=np.uint16)
tifffile.imwrite(OUT / "grey16_2x3.tif", g16)
rgb16 = np.stack([g16, 65535 - g16, np.full_like(g16, 12345)], axis=-1)
tifffile.imwrite(OUT / "rgb16_2x3.tif", rgb16, photometric="rgb")
f32 = np.array([[0.0, -0.5, 1.5], [0.25, 1e-8, 3.0]], dtype="<f4")
tifffile.imwrite(OUT / "grey_f32_2x3.tif", f32)
tifffile.imwrite(OUT / "rgb_f32_2x3.tif",
                 np.stack([f32, f32 * 2, f32 - 1], axis=-1).astype("<f4"),
                 photometric="rgb")
print("wrote images", sorted(p.name for p in OUT.glob("*.[pt][ni][gf]")))

# More encoders' variants: a 16-bit grey PNG and a palette PNG (Pillow), a
# Deflate-compressed and a multi-page TIFF (tifffile, only page 0 is read).
PILImage.fromarray(g16).save(OUT / "grey16_2x3.png")
pal = PILImage.fromarray(rgba8[..., :3], mode="RGB").quantize(colors=8)
pal.save(OUT / "palette_2x3.png")
np.save(OUT / "palette_2x3_rgb.npy",
        (np.asarray(pal.convert("RGB")).astype("<f4") / 255.0))
tifffile.imwrite(OUT / "grey16_deflate_2x3.tif", g16, compression="zlib")
with tifffile.TiffWriter(OUT / "pages_2x3.tif") as tw:
    tw.write(g16)
    tw.write(65535 - g16)
print("wrote variants")
