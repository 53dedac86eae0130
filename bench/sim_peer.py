"""A straightforward focus-sweep capture simulator with NumPy and OpenCV,
the peer of `ipsf simulate` in bench/sim_run.sh.

usage: python sim_peer.py PHOTO.npy OUT.npy S_B_PX_PER_S ROT_DEG_PER_S VX_PX_PER_S [SAMPLES]

One whole-frame object at the depth in focus at mid-exposure (so the blur
radius at time t is s_b |t|, T = 1 s, t in [-1/2, 1/2]), rotating at
ROT_DEG_PER_S counter-clockwise on screen about the frame centre and
translating at VX_PX_PER_S along +x. Per time sample (midpoints, SAMPLES,
default 128): one OpenCV cubic warp of the photograph onto the frame plus a
margin of R + 2 px (mirror-extended), and one FFT product with that
instant's pill box (area-antialiased, 4 x 4 supersampling per pixel); the
spectra are summed and inverted once. Prints `peer_seconds S` (the work,
file reading excluded) and writes the capture (float32, frame-sized).
"""
import sys
import time

import cv2
import numpy as np


def pillbox(r):
    """Disc of radius r px, each element its area fraction (4 x 4
    supersampling), normalised to sum 1."""
    h = int(np.ceil(r)) + 1
    sub = (np.arange(4) + 0.5) / 4 - 0.5
    y, x = np.mgrid[-h : h + 1, -h : h + 1].astype(np.float64)
    yy = (y[..., None, None] + sub[:, None]).reshape(2 * h + 1, 2 * h + 1, -1)
    xx = (x[..., None, None] + sub[None, :]).reshape(2 * h + 1, 2 * h + 1, -1)
    k = ((xx**2 + yy**2) <= max(r, 0.5) ** 2).mean(axis=-1)
    return k / k.sum()


def main():
    photo = np.load(sys.argv[1]).astype(np.float32)
    out_path = sys.argv[2]
    s_b, rot, vx = (float(v) for v in sys.argv[3:6])
    n_t = int(sys.argv[6]) if len(sys.argv) > 6 else 128
    t0 = time.perf_counter()
    hgt, wid = photo.shape
    r_max = s_b / 2
    m = int(np.ceil(r_max)) + 2
    ch, cw = hgt + 2 * m, wid + 2 * m
    fh, fw = cv2.getOptimalDFTSize(ch), cv2.getOptimalDFTSize(cw)
    c = np.array([(wid - 1) / 2, (hgt - 1) / 2])  # frame centre, photo px
    acc = np.zeros((fh, fw // 2 + 1), np.complex128)
    for i in range(n_t):
        t = -0.5 + (i + 0.5) / n_t
        a = np.deg2rad(rot * t)
        co, si = np.cos(a), np.sin(a)
        # Material point p shows at q = c + R(a)(p - c) + v t (counter-clockwise
        # on screen, y down); canvas pixel x is frame position x - m. Inverse
        # map for warpAffine: p = c + R(-a)(x - m - c - v t).
        lin = np.array([[co, -si], [si, co]])
        off = c - lin @ (c + np.array([m + vx * t, m]))
        mat = np.hstack([lin, off[:, None]])
        warped = cv2.warpAffine(
            photo,
            mat,
            (cw, ch),
            flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REFLECT,
        )
        k = pillbox(s_b * abs(t))
        kp = np.zeros((fh, fw), np.float32)
        kh = k.shape[0] // 2
        kp[: k.shape[0], : k.shape[1]] = k
        kp = np.roll(kp, (-kh, -kh), axis=(0, 1))
        acc += np.fft.rfft2(warped, s=(fh, fw)) * np.fft.rfft2(kp)
    img = np.fft.irfft2(acc / n_t, s=(fh, fw))[m : m + hgt, m : m + wid]
    print(f"peer_seconds {time.perf_counter() - t0:.3f}")
    np.save(out_path, img.astype(np.float32))


if __name__ == "__main__":
    main()
