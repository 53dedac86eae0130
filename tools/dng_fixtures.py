#!/usr/bin/env python3
"""Writes the small DNG files that crates/ipsf-core/tests/dng.rs reads.

Run from the repository root (needs numpy and tifffile; CI does not run
this, the files are committed):

    python3 tools/dng_fixtures.py

Each good file is an uncompressed 16-bit Bayer DNG whose raw IFD is the
first IFD (NewSubFileType 0, PhotometricInterpretation 32803 = CFA), with
the DNG tags that set its levels and white balance. Beside each good file,
`NAME.expected.npy` holds the mosaic the reader must return, computed here
from the DNG specification's definitions: (raw - BlackLevel[tile position])
/ (WhiteLevel - BlackLevel), times the as-shot white balance
1 / AsShotNeutral scaled so its smallest factor is 1, clipped to [0, 1],
cropped to ActiveArea (whose top-left corner is, by the specification, the
origin of the CFA and black-level patterns). The raw values are a smooth colour scene plus a
saturated corner, so clipping and white balance are both exercised.
"""
import pathlib

import numpy as np
import tifffile

OUT = pathlib.Path("crates/ipsf-core/tests/data/dng")
OUT.mkdir(parents=True, exist_ok=True)

COLOURS = {"R": 0, "G": 1, "B": 2}


def tags(cfa, black, white, neutral, active=None, repeat=(2, 2)):
    """DNG extratags for tifffile: (code, dtype, count, value, writeonce)."""
    t = [
        (271, "s", 0, "ipsf", True),                          # Make
        (272, "s", 0, "fixture", True),                       # Model
        (50706, "B", 4, (1, 4, 0, 0), True),                  # DNGVersion
        (50707, "B", 4, (1, 1, 0, 0), True),                  # DNGBackwardVersion
        (50708, "s", 0, "ipsf fixture", True),                # UniqueCameraModel
        (33421, "H", 2, (len(cfa) // 2 if len(cfa) != 9 else 3,) * 2, True),  # CFARepeatPatternDim
        (33422, "B", len(cfa), tuple(cfa), True),             # CFAPattern
        (50713, "H", 2, repeat, True),                        # BlackLevelRepeatDim
        (50714, "H", len(black), tuple(black), True),         # BlackLevel
        (50717, "H", 1, white, True),                         # WhiteLevel
        # AsShotNeutral as rationals (numerator, denominator).
        (50728, "2I", 3, tuple(v for n in neutral for v in (int(n * 10000), 10000)), True),
        # ColorMatrix1: identity (XYZ to camera), with CalibrationIlluminant1 = D65.
        (50721, "2i", 9, tuple(v for i in range(9) for v in ((10000 if i % 4 == 0 else 0), 10000)), True),
        (50778, "H", 1, 21, True),
    ]
    if active is not None:
        t.append((50829, "I", 4, tuple(active), True))        # ActiveArea: top, left, bottom, right
    return t


def scene(h, w):
    """A smooth colour scene in [0, 1] per channel, with a saturated corner."""
    y, x = np.mgrid[0:h, 0:w]
    rgb = np.stack([0.2 + 0.5 * x / w, 0.3 + 0.4 * y / h, 0.15 + 0.3 * (x + y) / (h + w)], -1)
    rgb[: h // 4, : w // 4] = 1.5  # above white: clipped in the raw data
    return rgb


def write(name, pattern, black, white, neutral, h=16, w=24, active=None):
    cfa = [COLOURS[c] for c in pattern]
    wb = 1.0 / np.asarray(neutral, dtype=np.float64)
    wb /= wb.min()
    rgb = scene(h, w)
    raw = np.zeros((h, w), dtype=np.float64)
    blk = np.zeros((h, w), dtype=np.float64)
    # The DNG specification puts the origin of CFAPattern and of the
    # BlackLevel repeat pattern at the top-left corner of the ActiveArea.
    t0, l0 = (active[0], active[1]) if active is not None else (0, 0)
    for y in range(h):
        for x in range(w):
            q = ((y - t0) % 2) * 2 + ((x - l0) % 2)
            c = cfa[q]
            b = black[q]
            # Linear light -> raw: undo the white balance, scale to the levels.
            raw[y, x] = b + rgb[y, x, c] / wb[c] * (white - b)
            blk[y, x] = b
    raw = np.clip(np.round(raw), 0, white).astype(np.uint16)
    tifffile.imwrite(OUT / f"{name}.dng", raw, photometric=32803,
                     extratags=tags(cfa, black, white, neutral, active),
                     metadata=None)
    # The expected mosaic, from the definitions above.
    c_of = np.array([[cfa[((y - t0) % 2) * 2 + ((x - l0) % 2)] for x in range(w)]
                     for y in range(h)])
    exp = np.clip((raw - blk) / (white - blk) * wb[c_of], 0.0, 1.0)
    if active is not None:
        t, l, b, r = active
        exp = exp[t:b, l:r]
    np.save(OUT / f"{name}.expected.npy", exp.astype("<f4"))


write("rggb", "RGGB", black=(512, 520, 516, 524), white=16383, neutral=(0.5, 1.0, 0.8))
write("bggr_active", "BGGR", black=(256, 256, 256, 256), white=4095, neutral=(0.6, 1.0, 0.5),
      active=(1, 1, 15, 23))
write("grbg", "GRBG", black=(0, 0, 0, 0), white=65535, neutral=(1.0, 1.0, 1.0))

# Bad files: a 2 x 2 pattern that is not Bayer (greens side by side), and
# an X-Trans-like 3 x 3 pattern.
raw = np.full((8, 8), 1000, dtype=np.uint16)
tifffile.imwrite(OUT / "bad_cfa_rgbg.dng", raw, photometric=32803,
                 extratags=tags([0, 1, 2, 1], (0,) * 4, 4095, (1, 1, 1)), metadata=None)
tifffile.imwrite(OUT / "bad_cfa_3x3.dng", raw, photometric=32803,
                 extratags=tags([1, 0, 1, 2, 1, 2, 1, 0, 1], (0,) * 4, 4095, (1, 1, 1)),
                 metadata=None)
# Already demosaiced (LinearRaw, three samples per pixel).
lin = np.full((8, 8, 3), 1000, dtype=np.uint16)
tifffile.imwrite(OUT / "bad_linear_raw.dng", lin, photometric=34892,
                 extratags=[t for t in tags([0, 1, 1, 2], (0,) * 4, 4095, (1, 1, 1))
                            if t[0] not in (33421, 33422)], metadata=None)
print("tifffile", tifffile.__version__, "wrote", sorted(p.name for p in OUT.iterdir()))
