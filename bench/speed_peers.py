#!/usr/bin/env python3
"""Inputs and peers for bench/speed.sh.

    python speed_peers.py gen OUT.tif WIDTH HEIGHT CHANNELS WINDOWS K.npy SEED
    python speed_peers.py skimage IN.tif K.npy BALANCE RUNS
    python speed_peers.py floor IN.tif OUT.tif RUNS
    python speed_peers.py ipsf IN.tif METHOD RADIUS RUNS

gen: a blurred test scene as a 16-bit TIFF (grey, or RGB with CHANNELS 3):
piecewise-constant discs and rectangles of values 0.05-0.9 (per channel),
WINDOWS windows of 170 x 120 px at 2.5x full scale, blurred by the kernel
K.npy (`ipsf kernel --radius 8`), Poisson-Gaussian noise (full well 4000 e-,
read noise 0.003), quantised to uint16 (the windows clip at 65535). Seeded,
so the same arguments write the same file. Prints the clipped fraction.

The timing subcommands each run in their own process and print one line,
`wall_s cpu_s peak_mb`: the best of RUNS by wall-clock seconds, that run's
CPU seconds (user + sys of the process, all threads) and the process's peak
resident set (interpreter, libraries, image and work). The in-memory peers
first run once on a 64 x 64 corner (lazy imports, thread pool), untimed.

skimage: skimage.restoration.wiener(plane, kernel, BALANCE, clip=False) on
each plane of the image in memory (file reading excluded; float32 planes and
kernel, as bench/peers.py).
floor: tifffile read + one numpy rfft2/irfft2 pair per plane at the image's
size + tifffile 16-bit write, timed whole (interpreter start-up excluded).
ipsf: ipsf.deblur(image, radius=RADIUS, method=METHOD) in memory on the
image ipsf.read_image reads (as the command line reads it); METHOD `default`
passes no method. Needs only numpy and ipsf (runs in the CI venv).
"""
import resource
import sys
import time


def peak_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def best_of(f, runs):
    """(wall, cpu) of the fastest of `runs` calls of f."""
    best = None
    for _ in range(runs):
        c0, t0 = time.process_time(), time.perf_counter()
        f()
        t, c = time.perf_counter() - t0, time.process_time() - c0
        if best is None or t < best[0]:
            best = (t, c)
    return best


def report(wall, cpu):
    print(f"{wall:.4f} {cpu:.4f} {peak_mb():.0f}")


def planes(img):
    return [img] if img.ndim == 2 else [img[..., c] for c in range(img.shape[2])]


def gen(out, w, h, chans, windows, kpath, seed):
    import numpy as np
    import tifffile
    from scipy.signal import fftconvolve

    rng = np.random.default_rng(seed)
    k = np.load(kpath).astype(np.float64)
    img = np.full((h, w, chans), 0.3, np.float32)
    # Shapes drawn in their bounding boxes (fast at 24 MP): one per 4000 px.
    for _ in range(max(8, h * w // 4000)):
        val = rng.uniform(0.05, 0.9, chans).astype(np.float32)
        cy, cx = rng.uniform(0, h), rng.uniform(0, w)
        if rng.random() < 0.5:
            r = rng.uniform(3, 80)
            y0, y1 = max(0, int(cy - r)), min(h, int(cy + r) + 1)
            x0, x1 = max(0, int(cx - r)), min(w, int(cx + r) + 1)
            if y0 >= y1 or x0 >= x1:
                continue
            yy, xx = np.ogrid[y0:y1, x0:x1]
            m = (yy - cy) ** 2 + (xx - cx) ** 2 < r * r
            img[y0:y1, x0:x1][m] = val
        else:
            hh, ww = rng.uniform(4, 120, 2)
            y0, y1 = max(0, int(cy - hh)), min(h, int(cy + hh))
            x0, x1 = max(0, int(cx - ww)), min(w, int(cx + ww))
            img[y0:y1, x0:x1] = val
    # Clipped windows, 170 x 120 at 2.5x full scale, inside the frame.
    for _ in range(windows):
        y0 = int(rng.integers(0, max(1, h - 120)))
        x0 = int(rng.integers(0, max(1, w - 170)))
        img[y0 : y0 + 120, x0 : x0 + 170] = 2.5
    full_well, read = 4000.0, 0.003
    out_img = np.empty((h, w, chans), np.uint16)
    for c in range(chans):
        b = fftconvolve(img[..., c].astype(np.float64), k, mode="same")
        y = rng.poisson(np.clip(b, 0, None) * full_well) / full_well
        y += rng.normal(0, read, y.shape)
        out_img[..., c] = np.clip(np.round(y * 65535.0), 0, 65535).astype(np.uint16)
    clipped = float((out_img == 65535).mean())
    if chans == 1:
        tifffile.imwrite(out, out_img[..., 0], photometric="minisblack", metadata=None)
    else:
        tifffile.imwrite(out, out_img, photometric="rgb", metadata=None)
    kind = "grey" if chans == 1 else "RGB"
    print(f"wrote {out}: {w} x {h} {kind} 16-bit, {100 * clipped:.2f} % of samples clipped")


def skimage_peer(inp, kpath, balance, runs):
    import numpy as np
    import tifffile
    from skimage import restoration

    img = tifffile.imread(inp).astype(np.float32) / 65535.0
    k = np.load(kpath).astype(np.float32)
    ps = planes(img)
    restoration.wiener(ps[0][:64, :64], k, balance, clip=False)  # warm-up: lazy imports
    wall, cpu = best_of(lambda: [restoration.wiener(p, k, balance, clip=False) for p in ps], runs)
    report(wall, cpu)


def floor_peer(inp, out, runs):
    import numpy as np
    import tifffile

    def once():
        img = tifffile.imread(inp)
        res = np.empty(img.shape, np.uint16)
        for c, p in enumerate(planes(img)):
            x = p.astype(np.float32) / 65535.0
            y = np.fft.irfft2(np.fft.rfft2(x), s=x.shape)
            q = np.clip(np.round(y * 65535.0), 0, 65535).astype(np.uint16)
            if img.ndim == 2:
                res = q
            else:
                res[..., c] = q
        tifffile.imwrite(out, res, photometric="minisblack" if img.ndim == 2 else "rgb", metadata=None)

    wall, cpu = best_of(once, runs)
    report(wall, cpu)


def ipsf_peer(inp, method, radius, runs):
    import warnings

    import ipsf

    img = ipsf.read_image(inp)
    kw = {} if method == "default" else {"method": method}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ipsf.deblur(img[:64, :64], radius=radius, **kw)  # warm-up: thread pool, plans
        wall, cpu = best_of(lambda: ipsf.deblur(img, radius=radius, **kw), runs)
    report(wall, cpu)


def main():
    a = sys.argv[1:]
    if not a:
        sys.exit(__doc__)
    cmd = a[0]
    if cmd == "gen" and len(a) == 8:
        gen(a[1], int(a[2]), int(a[3]), int(a[4]), int(a[5]), a[6], int(a[7]))
    elif cmd == "skimage" and len(a) == 5:
        skimage_peer(a[1], a[2], float(a[3]), int(a[4]))
    elif cmd == "floor" and len(a) == 4:
        floor_peer(a[1], a[2], int(a[3]))
    elif cmd == "ipsf" and len(a) == 5:
        ipsf_peer(a[1], a[2], float(a[3]), int(a[4]))
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
