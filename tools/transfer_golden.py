#!/usr/bin/env python3
"""Writes crates/ipsf-core/tests/data/transfer_golden.csv, the reference
values that crates/ipsf-core/tests/all/transfer.rs checks ipsf_core::transfer
against (to 1e-6).

Run from the repository root (needs numpy and colour-science; CI does not
run this, the file is committed):

    python3 tools/transfer_golden.py

Columns: `curve,direction,input,output`. `curve` is `srgb` (colour-science's
IEC 61966-2-1 implementation, `colour.models.eotf_sRGB` for decode and
`colour.models.eotf_inverse_sRGB` for encode) or `gamma:G`
(`colour.gamma_function`). Inputs: every 8-bit level v/255, every 1024th
16-bit level v/65535, and a logarithmic sweep of linear values.
"""
import pathlib

import colour
import numpy as np

OUT = pathlib.Path("crates/ipsf-core/tests/data/transfer_golden.csv")

stored = np.unique(np.concatenate([np.arange(256) / 255.0,
                                   np.arange(0, 65536, 1024) / 65535.0,
                                   [1.0]]))
linear = np.unique(np.concatenate([[0.0, 0.0031308, 1.0],
                                   np.logspace(-6, 0, 200)]))

rows = []
dec = colour.models.eotf_sRGB(stored)
enc = colour.models.eotf_inverse_sRGB(linear)
rows += [("srgb", "decode", v, o) for v, o in zip(stored, dec)]
rows += [("srgb", "encode", v, o) for v, o in zip(linear, enc)]
for g in (1.8, 2.2, 2.4):
    rows += [(f"gamma:{g}", "decode", v, o)
             for v, o in zip(stored, colour.gamma_function(stored, g))]
    rows += [(f"gamma:{g}", "encode", v, o)
             for v, o in zip(linear, colour.gamma_function(linear, 1.0 / g))]

with open(OUT, "w") as f:
    f.write("curve,direction,input,output\n")
    for c, d, v, o in rows:
        f.write(f"{c},{d},{v!r},{float(o)!r}\n")
print("colour-science", colour.__version__, "wrote", len(rows), "rows to", OUT)
