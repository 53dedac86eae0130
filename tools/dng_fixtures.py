#!/usr/bin/env python3
"""Writes the small DNG files that crates/ipsf-core/tests/all/dng.rs reads, and
the values an independent reader gives for them.

Run from the repository root, in a virtual environment with numpy and
rawpy (CI does not run this; the files are committed):

    python3 -m venv /tmp/v && /tmp/v/bin/pip install numpy rawpy pillow imagecodecs
    /tmp/v/bin/python tools/dng_fixtures.py

The files are written by this script's own TIFF writer (so that strips,
tiles, lossless JPEG and every DNG tag are under its control), at least
30 x 40 photosites (LibRaw reads no raw image under 22 px a side). Each
good file's raw IFD is the first IFD (NewSubFileType 0).

Beside each good file, `NAME.expected.npy` holds the values the reader must
return: for a Bayer file the mosaic (raw - BlackLevel[tile position]) /
(WhiteLevel - BlackLevel), times the as-shot white balance 1 / AsShotNeutral
scaled so its smallest factor is 1, clipped to [0, 1], cropped to the
ActiveArea and then to the DefaultCrop; for a LinearRaw file the same per
sample, (H, W, 3). The values are computed from the definitions with the
raw values this script wrote, and checked against what LibRaw (through
rawpy; versions printed by the script and written to
`crates/ipsf-core/tests/data/dng/READER.txt`) reads from the file: its raw
photosites after the LinearizationTable, decompressed, its black and white
levels and its as-shot white balance give the same values to 1e-6 at
every photosite LibRaw returns, or the script fails.

The raw values are a smooth colour scene plus a saturated corner, so
clipping and white balance are both exercised.

The lossy DNGs (8-bit baseline JPEG tiles, written with Pillow, which the
virtual environment then needs too) cannot be compared exactly: their
expected values are the definitions applied to what libjpeg decodes from
each tile, and LibRaw's distance from them is printed.
"""
import pathlib
import struct

import numpy as np

OUT = pathlib.Path("crates/ipsf-core/tests/data/dng")
OUT.mkdir(parents=True, exist_ok=True)

COLOURS = {"R": 0, "G": 1, "B": 2}

# TIFF types: code, struct format, size.
TYPES = {"B": (1, "B"), "s": (2, "s"), "H": (3, "H"), "I": (4, "I"), "2I": (5, "II"),
         "2i": (10, "ii")}


def ifd(ifd_tags, blocks, ifd_at):
    """One little-endian IFD placed at offset `ifd_at`, followed by its data.
    `ifd_tags`: (tag, type, values); `blocks`: byte strings placed after the
    IFD, whose offsets replace the placeholder value "offsets" of tags
    273/324 (strip/tile offsets). Returns the IFD's and its data's bytes."""
    entries = sorted(ifd_tags, key=lambda t: t[0])
    n = len(entries)
    data_at = ifd_at + 2 + 12 * n + 4
    extra = bytearray()

    def place(payload):
        nonlocal extra
        at = data_at + len(extra)
        extra += payload
        if len(extra) % 2:
            extra += b"\0"
        return at

    # The image data first, so their offsets are known.
    block_offsets = [place(b) for b in blocks]
    out_entries = []
    for tag, typ, vals in entries:
        if vals == "offsets":
            vals = block_offsets
        code, fmt = TYPES[typ]
        if typ == "s":
            payload = vals.encode() + b"\0"
            count = len(payload)
        else:
            vals = list(vals) if isinstance(vals, (list, tuple)) else [vals]
            if len(fmt) == 2:
                payload = b"".join(struct.pack("<" + fmt, *v) for v in vals)
            else:
                payload = struct.pack("<%d%s" % (len(vals), fmt), *vals)
            count = len(vals)
        if len(payload) <= 4:
            value = payload.ljust(4, b"\0")
        else:
            value = struct.pack("<I", place(payload))
        out_entries.append(struct.pack("<HHI", tag, code, count) + value)
    return struct.pack("<H", n) + b"".join(out_entries) + struct.pack("<I", 0) + bytes(extra)


def tiff(ifd_tags, blocks):
    """A little-endian TIFF with one IFD (see `ifd`). Returns the file's bytes."""
    return b"II*\0" + struct.pack("<I", 8) + ifd(ifd_tags, blocks, 8)


def tiff_with_subifd(preview_tags, preview_blocks, raw_tags, raw_blocks):
    """A little-endian TIFF whose first IFD is a preview (NewSubFileType 1)
    and whose raw image is in that IFD's SubIFD (tag 330), as Adobe's
    converter writes a DNG."""
    def first(sub_at):
        tags = [(254, "I", 1)] + list(preview_tags) + [(330, "I", sub_at)]
        return ifd(tags, preview_blocks, 8)

    sub_at = 8 + len(first(0))
    sub_at += sub_at % 2
    head = first(sub_at)
    return (b"II*\0" + struct.pack("<I", 8) + head + b"\0" * (sub_at - 8 - len(head))
            + ifd(raw_tags, raw_blocks, sub_at))


def ljpeg(samples, components, predictor=1):
    """Lossless JPEG (ITU T.81 process 14): predictor 1 (left) or 6
    (above + (left - above-left) / 2, as Blackmagic cameras write), point
    transform 0, 16-bit precision, one Huffman table whose 17 difference
    categories all have 5-bit codes. `samples` is (rows, cols) uint16; each
    row holds cols / components pixels of `components` interleaved samples
    (the layout DNG uses for a tile of cols photosites)."""
    rows, cols = samples.shape
    width = cols // components
    bits = bytearray()
    out = bytearray()

    def put(value, n):
        for i in range(n - 1, -1, -1):
            bits.append((value >> i) & 1)

    s = samples.astype(np.int64)
    for y in range(rows):
        for x in range(cols):
            if y == 0 and x < components:
                pred = 1 << 15
            elif x < components:
                pred = s[y - 1, x]
            elif y == 0 or predictor == 1:
                pred = s[y, x - components]
            else:
                ra, rb, rc = s[y, x - components], s[y - 1, x], s[y - 1, x - components]
                pred = rb + ((ra - rc) >> 1)
            d = (s[y, x] - pred) % 65536
            if d >= 32768:
                d -= 65536
            ssss = 16 if d == -32768 else int(abs(d)).bit_length()
            put(ssss, 5)
            if 0 < ssss < 16:
                put(d if d > 0 else d + (1 << ssss) - 1, ssss)
    while len(bits) % 8:
        bits.append(1)
    for i in range(0, len(bits), 8):
        byte = int("".join(map(str, bits[i:i + 8])), 2)
        out.append(byte)
        if byte == 0xFF:
            out.append(0)
    sof = struct.pack(">BHHB", 16, rows, width, components) + b"".join(
        struct.pack(">BBB", c + 1, 0x11, 0) for c in range(components))
    counts = [0] * 16
    counts[4] = 17
    dht = bytes([0x00]) + bytes(counts) + bytes(range(17))
    sos = struct.pack(">B", components) + b"".join(
        struct.pack(">BB", c + 1, 0x00) for c in range(components)) + bytes([predictor, 0, 0])

    def seg(marker, payload):
        return struct.pack(">BBH", 0xFF, marker, len(payload) + 2) + payload

    return (b"\xff\xd8" + seg(0xC3, sof) + seg(0xC4, dht) + seg(0xDA, sos) + bytes(out)
            + b"\xff\xd9")


def dng_tags(width, height, spp, black, white, neutral, cfa=None, active=None, repeat=None,
             crop=None, linearization=None, bits=16, photometric=32803, compression=1):
    """The IFD's tags, image layout tags excluded."""
    t = [
        (254, "I", 0),                                  # NewSubFileType: main image
        (256, "I", width), (257, "I", height),
        (258, "H", [bits] * spp), (259, "H", compression), (262, "H", photometric),
        (271, "s", "ipsf"), (272, "s", "fixture"), (274, "H", 1),
        (277, "H", spp), (284, "H", 1),
        (50706, "B", [1, 4, 0, 0]), (50707, "B", [1, 1, 0, 0]),
        (50708, "s", "ipsf fixture"),
        (50714, "H", list(black)), (50717, "H", [white] * (1 if spp == 1 else spp)),
        (50728, "2I", [(int(n * 10000), 10000) for n in neutral]),
        # ColorMatrix1: identity (XYZ to camera), CalibrationIlluminant1 = D65.
        (50721, "2i", [((10000 if i % 4 == 0 else 0), 10000) for i in range(9)]),
        (50778, "H", 21),
    ]
    if cfa is not None:
        side = int(round(len(cfa) ** 0.5))
        t += [(33421, "H", [side, side]), (33422, "B", list(cfa))]
    if repeat is not None:
        t.append((50713, "H", list(repeat)))            # BlackLevelRepeatDim
    if active is not None:
        t.append((50829, "I", list(active)))            # ActiveArea: top, left, bottom, right
    if crop is not None:
        # DefaultCropOrigin / DefaultCropSize (x, y), relative to the ActiveArea.
        t += [(50719, "I", [crop[0], crop[1]]), (50720, "I", [crop[2], crop[3]])]
    if linearization is not None:
        t.append((50712, "H", list(linearization)))     # LinearizationTable
    return t


def scene(h, w):
    """A smooth colour scene in [0, 1] per channel, with a saturated corner."""
    y, x = np.mgrid[0:h, 0:w]
    rgb = np.stack([0.2 + 0.5 * x / w, 0.3 + 0.4 * y / h, 0.15 + 0.3 * (x + y) / (h + w)], -1)
    rgb[: h // 4, : w // 4] = 1.5  # above white: clipped in the raw data
    return rgb


def wb_of(neutral):
    wb = 1.0 / np.asarray(neutral, dtype=np.float64)
    return wb / wb.min()


def bayer(name, pattern, black, white, neutral, h=32, w=48, active=None, repeat=(2, 2),
          crop=None, linearization=None, layout="strip", stored_bits=16):
    """A Bayer DNG. `black` has 4 values (repeat 2 x 2) or 1 (repeat 1 x 1),
    in reading order of the tile at the ActiveArea's corner. `layout`:
    "strip" (uncompressed, one strip), "strips" (uncompressed, 8 rows each),
    "ljpeg-tiles" (16 x 16 tiles, lossless JPEG, 2 components),
    "ljpeg-tiles-pred6" (16 x 16 tiles as 8 x 32 frames, predictor 6) or
    "ljpeg-strip" (one lossless-JPEG strip, 1 component). With a
    LinearizationTable the stored values are indices into it."""
    cfa = [COLOURS[c] for c in pattern]
    wb = wb_of(neutral)
    rgb = scene(h, w)
    t0, l0 = (active[0], active[1]) if active is not None else (0, 0)
    black4 = list(black) * 4 if len(black) == 1 else list(black)
    raw = np.zeros((h, w))
    blk = np.zeros((h, w))
    col = np.zeros((h, w), dtype=int)
    for y in range(h):
        for x in range(w):
            q = ((y - t0) % 2) * 2 + ((x - l0) % 2)
            c, b = cfa[q], black4[q]
            raw[y, x] = b + rgb[y, x, c] / wb[c] * (white - b)
            blk[y, x], col[y, x] = b, c
    raw = np.clip(np.round(raw), 0, white)
    if linearization is not None:
        table = np.asarray(linearization)
        # The stored index whose table value is nearest the raw value.
        stored = np.abs(table[None, None, :] - raw[..., None]).argmin(-1).astype(np.uint16)
        raw = table[stored].astype(np.float64)
    else:
        stored = raw.astype(np.uint16)
    compression = (7 if layout.startswith(("ljpeg", "dct12")) else 52546 if layout == "jxl-tiles"
                   else 1)
    tags = dng_tags(w, h, 1, black, white, neutral, cfa=cfa, active=active, repeat=repeat,
                    crop=crop, linearization=linearization, bits=stored_bits,
                    compression=compression)
    if layout == "strip":
        blocks = [stored.tobytes()]
        tags += [(273, "I", "offsets"), (278, "I", h), (279, "I", [len(blocks[0])])]
    elif layout == "strips":
        blocks = [stored[r:r + 8].tobytes() for r in range(0, h, 8)]
        tags += [(273, "I", "offsets"), (278, "I", 8), (279, "I", [len(b) for b in blocks])]
    elif layout == "ljpeg-strip":
        blocks = [ljpeg(stored, 1)]
        tags += [(273, "I", "offsets"), (278, "I", h), (279, "I", [len(blocks[0])])]
    elif layout == "ljpeg-tiles-pred6":
        # Blackmagic's layout: each 16 x 16 tile's samples as one frame of
        # 8 lines of 32 (the DNG specification asks only that the sample
        # counts match), predictor 6.
        blocks = [ljpeg(stored[ty:ty + 16, tx:tx + 16].reshape(8, 32), 1, predictor=6)
                  for ty in range(0, h, 16) for tx in range(0, w, 16)]
        tags += [(322, "I", 16), (323, "I", 16), (324, "I", "offsets"),
                 (325, "I", [len(b) for b in blocks])]
    elif layout == "ljpeg-tiles":
        # Tiles past the image's right and bottom edges are padded (with
        # the edge's values), as the TIFF specification requires.
        tw = th = 16
        padded = np.pad(stored, ((0, -h % th), (0, -w % tw)), mode="edge")
        blocks = [ljpeg(padded[ty:ty + th, tx:tx + tw], 2)
                  for ty in range(0, h, th) for tx in range(0, w, tw)]
        tags += [(322, "I", tw), (323, "I", th), (324, "I", "offsets"),
                 (325, "I", [len(b) for b in blocks])]
    elif layout == "dct12-tiles":
        # The lossy modes of cinema cameras: 16 x 16 tiles, each one 12-bit
        # extended-sequential DCT JPEG frame of one component and 8 lines of
        # 32 samples (only the counts match the tile), libjpeg-turbo through
        # imagecodecs at quality 90.
        import imagecodecs

        tw = th = 16
        padded = np.pad(stored, ((0, -h % th), (0, -w % tw)), mode="edge")
        blocks = [imagecodecs.jpeg8_encode(padded[ty:ty + th, tx:tx + tw].reshape(8, 32),
                                           level=90, bitspersample=12)
                  for ty in range(0, h, th) for tx in range(0, w, tw)]
        tags += [(322, "I", tw), (323, "I", th), (324, "I", "offsets"),
                 (325, "I", [len(b) for b in blocks])]
        # What libjpeg decodes from each tile is the raw image a reader sees.
        decoded = np.zeros_like(padded)
        k = 0
        for ty in range(0, h, th):
            for tx in range(0, w, tw):
                decoded[ty:ty + th, tx:tx + tw] = imagecodecs.jpeg8_decode(blocks[k]).reshape(16, 16)
                k += 1
        raw = decoded[:h, :w].astype(np.float64)
    elif layout == "jxl-tiles":
        # DNG 1.7's JPEG XL: 16 x 16 tiles, lossless, at `stored_bits` bits
        # per sample (libjxl through imagecodecs).
        import imagecodecs

        tw = th = 16
        padded = np.pad(stored, ((0, -h % th), (0, -w % tw)), mode="edge")
        blocks = [imagecodecs.jpegxl_encode(padded[ty:ty + th, tx:tx + tw], lossless=True,
                                            bitspersample=stored_bits)
                  for ty in range(0, h, th) for tx in range(0, w, tw)]
        tags += [(322, "I", tw), (323, "I", th), (324, "I", "offsets"),
                 (325, "I", [len(b) for b in blocks])]
    (OUT / f"{name}.dng").write_bytes(tiff(tags, blocks))
    full = np.clip((raw - blk) / (white - blk) * wb[col], 0.0, 1.0)
    if layout == "dct12-tiles":
        try:
            theirs, top, left = libraw_bayer(name)
            print(f"{name}: max |libjpeg definition - LibRaw| = "
                  f"{float(np.abs(full[top:top + theirs.shape[0], left:left + theirs.shape[1]] - theirs).max()):.2e}")
        except Exception as e:
            print(f"{name}: LibRaw does not read it ({e})")
        save(name, full)
        return
    if layout == "jxl-tiles":
        # LibRaw reads JPEG XL DNGs only when built with libjxl: the stored
        # values are checked against imagecodecs' decode instead.
        import imagecodecs

        back = np.concatenate([np.concatenate(
            [imagecodecs.jpegxl_decode(blocks[r * ((w + 15) // 16) + c])
             for c in range((w + 15) // 16)], axis=1) for r in range((h + 15) // 16)], axis=0)
        if not (back[:h, :w] == stored).all():
            raise SystemExit(f"{name}: the JPEG XL tiles do not decode to the stored values")
        try:
            theirs, top, left = libraw_bayer(name)
            compare(name, full[top:top + theirs.shape[0], left:left + theirs.shape[1]], theirs)
        except Exception as e:
            print(f"{name}: LibRaw does not read it ({e}); the tiles decode exactly")
        if stored_bits not in (8, 16):
            return  # refused by the reader: no expected values
        save(name, full)
        return
    theirs, top, left = libraw_bayer(name)
    compare(name, full[top:top + theirs.shape[0], left:left + theirs.shape[1]], theirs)
    mine = full
    if active is not None:
        a = active
        mine = mine[a[0]:a[2], a[1]:a[3]]
    if crop is not None:
        mine = mine[crop[1]:crop[1] + crop[3], crop[0]:crop[0] + crop[2]]
    save(name, mine)


def linear_raw(name, black, white, neutral, h=32, w=48):
    """A LinearRaw DNG: 3 samples per pixel, one black level per sample
    (BlackLevelRepeatDim 1 x 1), uncompressed, one strip."""
    wb = wb_of(neutral)
    rgb = scene(h, w)
    blk = np.asarray(black, dtype=np.float64)
    raw = np.clip(np.round(blk + rgb / wb * (white - blk)), 0, white)
    tags = dng_tags(w, h, 3, black, white, neutral, repeat=(1, 1), photometric=34892)
    data = raw.astype(np.uint16).tobytes()
    tags += [(273, "I", "offsets"), (278, "I", h), (279, "I", [len(data)])]
    (OUT / f"{name}.dng").write_bytes(tiff(tags, [data]))
    mine = np.clip((raw - blk) / (white - blk) * wb, 0.0, 1.0)
    compare(name, mine, libraw_linear(name))
    save(name, mine)


def lossy_linear_raw(name, neutral, subsampling, linearization=None, h=32, w=48, tile=16):
    """A lossy LinearRaw DNG as Adobe's converter writes one: 8-bit samples in
    baseline JPEG tiles (Compression 34892, written by Pillow's libjpeg at
    quality 90 with chroma `subsampling`: 0 is 4:4:4, 2 is 4:2:0), in the
    SubIFD of a preview IFD, with an optional LinearizationTable from the
    8-bit values to 16-bit levels (WhiteLevel 65535, else 255).

    The expected values are the DNG definitions applied to the samples
    libjpeg (through Pillow) decodes from each tile; a decoder with another
    IDCT or chroma upsampling differs from them by its own rounding. LibRaw
    (rawpy) is asked too, and its values are printed beside them."""
    import io

    from PIL import Image as PilImage

    wb = wb_of(neutral)
    rgb = np.clip(scene(h, w), 0.0, 1.0)
    white = 65535 if linearization is not None else 255
    lin = rgb / wb * white
    if linearization is not None:
        table = np.asarray(linearization, dtype=np.float64)
        stored = np.abs(table[None, None, None, :] - lin[..., None]).argmin(-1).astype(np.uint8)
    else:
        table = np.arange(256, dtype=np.float64)
        stored = np.clip(np.round(lin), 0, 255).astype(np.uint8)
    padded = np.pad(stored, ((0, -h % tile), (0, -w % tile), (0, 0)), mode="edge")
    blocks, decoded = [], np.zeros_like(padded)
    for ty in range(0, padded.shape[0], tile):
        for tx in range(0, padded.shape[1], tile):
            buf = io.BytesIO()
            PilImage.fromarray(padded[ty:ty + tile, tx:tx + tile]).save(
                buf, "JPEG", quality=90, subsampling=subsampling)
            blocks.append(buf.getvalue())
            decoded[ty:ty + tile, tx:tx + tile] = np.asarray(PilImage.open(io.BytesIO(blocks[-1])))
    tags = dng_tags(w, h, 3, (0, 0, 0), white, neutral, repeat=(1, 1), photometric=34892,
                    linearization=linearization, bits=8, compression=34892)
    # The DNG specification's file-wide tags (version, camera, colour) sit in
    # the first IFD; the raw image's own (levels, table, layout) in its IFD.
    global_tags = {271, 272, 274, 50706, 50707, 50708, 50721, 50728, 50778}
    preview = np.full((8, 12, 3), 128, dtype=np.uint8)
    preview_tags = [t for t in tags if t[0] in global_tags] + [
        (256, "I", 12), (257, "I", 8), (258, "H", [8, 8, 8]), (259, "H", 1), (262, "H", 2),
        (277, "H", 3), (284, "H", 1), (273, "I", "offsets"), (278, "I", 8),
        (279, "I", [preview.nbytes])]
    tags = [t for t in tags if t[0] not in global_tags]
    tags += [(322, "I", tile), (323, "I", tile), (324, "I", "offsets"),
             (325, "I", [len(b) for b in blocks])]
    (OUT / f"{name}.dng").write_bytes(
        tiff_with_subifd(preview_tags, [preview.tobytes()], tags, blocks))
    mine = np.clip(table[decoded[:h, :w]] / white * wb, 0.0, 1.0)
    try:
        theirs = libraw_linear(name)
        print(f"{name}: max |libjpeg definition - LibRaw| = "
              f"{float(np.abs(mine - theirs).max()):.2e}")
    except Exception as e:  # LibRaw may lack a JPEG decoder for lossy DNG
        print(f"{name}: LibRaw does not read it: {e}")
    save(name, mine)


def libraw_bayer(name):
    """The mosaic from what LibRaw reads: its visible photosites, black per
    colour index, white level, as-shot balance; with the visible area's
    top-left corner in the full raw image. (LibRaw moves an odd ActiveArea
    origin to the next even photosite and keeps no DefaultCrop in the raw
    image, so its photosites are compared where it has them, and the crops
    are the DNG specification's.)"""
    import rawpy

    with rawpy.imread(str(OUT / f"{name}.dng")) as r:
        v = r.raw_image_visible.astype(np.float64)
        colors = r.raw_colors_visible
        black = np.asarray(r.black_level_per_channel, dtype=np.float64)[colors]
        white = float(r.white_level)
        cam = np.asarray(r.camera_whitebalance[:3], dtype=np.float64)
        wb = cam / cam.min()
        # LibRaw's colour indices: 0 R, 1 G, 2 B, 3 the second green.
        c3 = np.where(colors == 3, 1, colors)
        u = np.clip((v - black) / (white - black) * wb[c3], 0.0, 1.0)
        return u, r.sizes.top_margin, r.sizes.left_margin


def libraw_linear(name):
    """The expected linear image from what LibRaw reads: its 3-sample raw
    image, black per sample, white level, as-shot balance."""
    import rawpy

    with rawpy.imread(str(OUT / f"{name}.dng")) as r:
        v = np.asarray(r.raw_image_visible, dtype=np.float64)
        black = np.asarray(r.black_level_per_channel[:3], dtype=np.float64)
        white = float(r.white_level)
        cam = np.asarray(r.camera_whitebalance[:3], dtype=np.float64)
    wb = cam / cam.min()
    return np.clip((v[..., :3] - black) / (white - black) * wb, 0.0, 1.0)


def compare(name, mine, theirs):
    """Fails unless the definition's values equal LibRaw's to 1e-6."""
    if mine.shape != theirs.shape:
        raise SystemExit(f"{name}: shape {mine.shape} here, {theirs.shape} from LibRaw")
    worst = float(np.abs(mine - theirs).max())
    if worst > 1e-6:
        raise SystemExit(f"{name}: differs from LibRaw by {worst}")
    print(f"{name}: LibRaw reads {theirs.shape}, max |definition - LibRaw| = {worst:.2e}")


def save(name, expected):
    np.save(OUT / f"{name}.expected.npy", expected.astype("<f4"))


# Every 2 x 2 Bayer phase; levels per tile position and single.
bayer("rggb", "RGGB", black=(512, 520, 516, 524), white=16383, neutral=(0.5, 1.0, 0.8))
bayer("bggr_active", "BGGR", black=(256, 256, 256, 256), white=4095, neutral=(0.6, 1.0, 0.5),
      active=(1, 1, 31, 47))
bayer("grbg", "GRBG", black=(0, 0, 0, 0), white=65535, neutral=(1.0, 1.0, 1.0))
bayer("gbrg_black1", "GBRG", black=(600,), white=15000, neutral=(0.7, 1.0, 0.55),
      repeat=(1, 1), layout="strips")
# DefaultCrop inside an ActiveArea (odd origin: the crop's pattern is shifted).
bayer("rggb_crop", "RGGB", black=(100, 110, 120, 130), white=16000, neutral=(0.5, 1.0, 0.8),
      active=(2, 2, 32, 48), crop=(3, 1, 36, 26))
# LinearizationTable: stored indices (below 4096, in 16-bit samples) into a
# table up to 16383.
bayer("grbg_linearized", "GRBG", black=(200, 200, 200, 200), white=16383,
      neutral=(0.6, 1.0, 0.7),
      linearization=[int(round(16383 * (i / 4095) ** 1.6)) for i in range(4096)])
# Lossless JPEG: 16 x 16 tiles of two interleaved components (the layout of
# CinemaDNG and Adobe's converter), partial at the right and bottom edges;
# tiles as frames of another shape with predictor 6 (Blackmagic); one
# single-component strip.
bayer("bggr_ljpeg_tiles", "BGGR", black=(64, 64, 64, 64), white=4095, neutral=(0.55, 1.0, 0.6),
      h=30, w=40, layout="ljpeg-tiles")
bayer("gbrg_ljpeg_pred6", "GBRG", black=(256, 256, 256, 256), white=4095,
      neutral=(0.5, 1.0, 0.7), layout="ljpeg-tiles-pred6")
bayer("rggb_ljpeg_strip", "RGGB", black=(128, 130, 132, 134), white=65535,
      neutral=(0.5, 1.0, 0.9), layout="ljpeg-strip")
# JPEG XL tiles (DNG 1.7): 16-bit, read; 10-bit, as recent phones write
# them, refused by name (rawler renders 8- and 16-bit JPEG XL only).
bayer("rggb_jxl_tiles", "RGGB", black=(512, 512, 512, 512), white=16383,
      neutral=(0.5, 1.0, 0.8), layout="jxl-tiles")
bayer("bad_jxl_10bit", "RGGB", black=(64, 64, 64, 64), white=1023, neutral=(0.5, 1.0, 0.8),
      layout="jxl-tiles", stored_bits=10)
# 12-bit DCT JPEG tiles in Compression 7 (Blackmagic's lossy modes).
bayer("gbrg_dct12_tiles", "GBRG", black=(256, 256, 256, 256), white=4095,
      neutral=(0.5, 1.0, 0.7), layout="dct12-tiles")
# LinearRaw: three samples per pixel, no mosaic.
# (One black level for the three samples: with different ones LibRaw folds
# their ranges into its as-shot balance, cam_mul[c] (white - black[0]) /
# (white - black[c]), so its balance would not be AsShotNeutral's.)
linear_raw("linear_raw", black=(120, 120, 120), white=16383, neutral=(0.6, 1.0, 0.75))

# Lossy DNG (Compression 34892): LinearRaw 8-bit baseline JPEG tiles in a
# SubIFD with a LinearizationTable (as Adobe's converter writes them), chroma
# 4:4:4 and 4:2:0.
GAMMA_TABLE = [int(round(65535 * (i / 255) ** 2.2)) for i in range(256)]
lossy_linear_raw("lossy_linear_raw", neutral=(0.6, 1.0, 0.75), subsampling=0,
                 linearization=GAMMA_TABLE)
lossy_linear_raw("lossy_linear_raw_420", neutral=(0.5, 1.0, 0.8), subsampling=2,
                 linearization=GAMMA_TABLE)

# Refused files: a 2 x 2 pattern that is not Bayer (greens side by side),
# a 3 x 3 pattern, an X-Trans 6 x 6 pattern.
raw = np.full((32, 48), 1000, dtype=np.uint16)
for name, cfa in (("bad_cfa_rgbg", [0, 1, 2, 1]), ("bad_cfa_3x3", [1, 0, 1, 2, 1, 2, 1, 0, 1]),
                  ("bad_cfa_xtrans", [1, 1, 0, 1, 1, 2, 1, 1, 2, 1, 1, 0, 2, 0, 1, 0, 2, 1,
                                      1, 1, 2, 1, 1, 0, 1, 1, 0, 1, 1, 2, 0, 2, 1, 2, 0, 1])):
    tags = dng_tags(48, 32, 1, (0,) * 4, 4095, (1, 1, 1), cfa=cfa, repeat=(2, 2))
    tags += [(273, "I", "offsets"), (278, "I", 32), (279, "I", [raw.nbytes])]
    (OUT / f"{name}.dng").write_bytes(tiff(tags, [raw.tobytes()]))
old = OUT / "bad_linear_raw.dng"
if old.exists():
    old.unlink()

import rawpy  # noqa: E402

(OUT / "READER.txt").write_text(
    f"expected values read by rawpy {rawpy.__version__} "
    f"(LibRaw {'.'.join(map(str, rawpy.libraw_version))}); files written by tools/dng_fixtures.py\n")
print("rawpy", rawpy.__version__, "LibRaw", rawpy.libraw_version,
      "wrote", sorted(p.name for p in OUT.iterdir()))
