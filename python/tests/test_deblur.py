"""ipsf.deblur against `ipsf deblur` on the same files; shapes, dtypes,
errors, and the GIL released while it runs."""

import threading
import time

import numpy as np
import pytest

import ipsf
from conftest import blurred_card


def _capture(n=96, colour=False):
    sharp = blurred_card(n)
    if colour:
        sharp = np.stack([sharp, sharp[::-1], sharp[:, ::-1]], axis=-1)
    k = ipsf.kernel(radius=4)
    # Circular blur by FFT (the kernel centre moved to (0, 0)), a little noise.
    pad = np.zeros((n, n))
    c = k.shape[0] // 2
    pad[: k.shape[0], : k.shape[1]] = k
    pad = np.roll(pad, (-c, -c), axis=(0, 1))
    H = np.fft.rfft2(pad)
    planes = sharp[..., None] if sharp.ndim == 2 else sharp
    blurred = np.stack([np.fft.irfft2(np.fft.rfft2(planes[..., i]) * H, s=(n, n))
                        for i in range(planes.shape[-1])], axis=-1)
    rng = np.random.default_rng(2)
    blurred = np.clip(blurred + rng.normal(0, 0.005, blurred.shape), 0, 1).astype(np.float32)
    if sharp.ndim == 2:
        blurred = blurred[..., 0]
    return sharp, blurred, k


@pytest.mark.parametrize(
    "kw,flags",
    [
        (dict(nsr=1e-2), ["--nsr", "1e-2"]),
        (dict(method="wiener", noise_sigma=0.005), ["--method", "wiener", "--noise-sigma", "0.005"]),
        (dict(), []),
        (dict(method="tv", noise_sigma=0.01), ["--method", "tv", "--noise-sigma", "0.01"]),
        (dict(method="richardson-lucy", iterations=5), ["--method", "richardson-lucy", "--iterations", "5"]),
        (dict(nsr=1e-3, boundary="circular"), ["--nsr", "1e-3", "--boundary", "circular"]),
        (dict(nsr=1e-3, boundary="periodic"), ["--nsr", "1e-3", "--boundary", "periodic"]),
        (dict(nsr=1e-3, boundary="unknown"), ["--nsr", "1e-3", "--boundary", "unknown"]),
        (dict(noise_sigma=0.005, boundary="reflect"), ["--noise-sigma", "0.005", "--boundary", "reflect"]),
        (dict(noise_sigma=0.005, clip=False), ["--noise-sigma", "0.005", "--no-clip"]),
        (dict(method="bm3d", noise_sigma=0.005), ["--method", "bm3d", "--noise-sigma", "0.005"]),
    ],
)
def test_deblur_equals_cli(cli, tmp_path, kw, flags):
    _, blurred, k = _capture()
    np.save(tmp_path / "in.npy", blurred)
    np.save(tmp_path / "k.npy", k)
    cli("deblur", tmp_path / "in.npy", "--kernel", tmp_path / "k.npy", *flags,
        "--out", tmp_path / "out.npy")
    expected = np.load(tmp_path / "out.npy")
    got = ipsf.deblur(blurred, k, **kw)
    assert got.dtype == np.float32 and got.shape == blurred.shape
    np.testing.assert_array_equal(got, expected)


def test_deblur_colour_and_dtypes(cli, tmp_path):
    sharp, blurred, k = _capture(64, colour=True)
    np.save(tmp_path / "in.npy", blurred)
    np.save(tmp_path / "k.npy", k)
    cli("deblur", tmp_path / "in.npy", "--kernel", tmp_path / "k.npy", "--nsr", "1e-2",
        "--out", tmp_path / "out.npy")
    got32 = ipsf.deblur(blurred, k, nsr=1e-2)
    np.testing.assert_array_equal(got32, np.load(tmp_path / "out.npy"))
    got64 = ipsf.deblur(blurred.astype(np.float64), k, nsr=1e-2)
    assert got64.dtype == np.float64 and got64.shape == blurred.shape
    np.testing.assert_array_equal(got64, got32.astype(np.float64))
    # Deblurring helps: closer to the sharp image than the capture is.
    assert ipsf.psnr(sharp, got32) > ipsf.psnr(sharp, blurred) + 3.0


def test_unnormalised_kernel_warns_and_matches():
    _, blurred, k = _capture(48)
    with pytest.warns(UserWarning, match="normalised to 1"):
        a = ipsf.deblur(blurred, 2.0 * k, nsr=1e-2)
    np.testing.assert_array_equal(a, ipsf.deblur(blurred, k, nsr=1e-2))


@pytest.mark.parametrize(
    "image,kernel,kw",
    [
        ("ok", "even", {}),
        ("ok", "ok", dict(nsr=-1.0)),
        ("ok", "ok", dict(nsr=1e-2, method="tv")),
        ("ok", "ok", dict(method="unknown")),
        ("ok", "ok", dict(boundary="wrap")),
        ("ok", "ok", dict(method="richardson-lucy", iterations=0)),
        ("ok", "ok", dict(noise_sigma=float("nan"))),
        ("nan", "ok", {}),
        ("int", "ok", {}),
        ("1d", "ok", {}),
        ("ok", "huge", {}),
        ("ok", "negative", {}),
        ("ok", "zero", {}),
    ],
)
def test_deblur_bad_input_raises_value_error(image, kernel, kw):
    _, blurred, k = _capture(32)
    images = {"ok": blurred, "nan": np.full((32, 32), np.nan, np.float32),
              "int": np.zeros((32, 32), np.int64), "1d": np.zeros(32, np.float32)}
    kernels = {"ok": k, "even": np.full((4, 4), 1 / 16), "huge": np.full((41, 41), 1 / 41**2),
               "negative": -k, "zero": np.zeros((3, 3))}
    with pytest.raises(ValueError):
        ipsf.deblur(images[image], kernels[kernel], **kw)


def test_a_second_thread_runs_while_deblur_runs():
    _, blurred, k = _capture(96)
    big = np.tile(blurred, (8, 8))  # 768 x 768, the default method: about a second
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.005)

    t = threading.Thread(target=count)
    t0 = time.perf_counter()
    t.start()
    ipsf.deblur(big, k, noise_sigma=0.005)
    t1 = time.perf_counter()
    stop.set()
    t.join()
    during = [x for x in ticks if t0 < x < t1]
    # With the GIL held for the whole call the counter could not tick; with
    # it released it ticks about every 5 ms.
    assert t1 - t0 > 0.05
    assert len(during) >= 0.25 * (t1 - t0) / 0.005, (len(during), t1 - t0)


def test_bm3d_beats_the_default_on_a_photograph():
    """``method="bm3d"`` on a focus-sweep capture of a photograph with a
    known sharp image (the Rust tests' fixture, tools/bm3d_golden.py: IPSF
    R = 12 px, sigma 0.01, 160 x 160): at least 0.9 dB over the default
    method on the frame less a 16 px border. Measured +0.93 dB (camera,
    30.69 vs 29.76) and +0.99 dB (astronaut, 30.03 vs 29.04) with the
    default unknown boundaries; +1.09 dB on both with the mirrored frame
    (``boundary="reflect"``), the default before."""
    from conftest import ROOT
    data = ROOT / "crates" / "ipsf-restore" / "tests" / "data" / "bm3d"
    k = np.load(data / "k_R12.npy")
    for name in ["camera", "astronaut"]:
        sharp = np.load(data / f"{name}_sharp.npy")
        capture = np.load(data / f"{name}_capture.npy")
        c = (slice(16, -16), slice(16, -16))
        score = {m: ipsf.psnr(sharp[c], ipsf.deblur(capture, k, method=m, noise_sigma=0.01,
                                                    saturation="none")[c])
                 for m in ["bm3d", "hyper-laplacian"]}
        assert score["bm3d"] >= score["hyper-laplacian"] + 0.9, (name, score)


def test_clip_false_keeps_a_highlight_above_full_scale():
    """A window at 3 x full scale, blurred and clipped at 1: with the clipped
    pixels as lower bounds the solve puts it above 1; ``clip=False`` keeps
    that in the returned array, the default clips to [0, 1]."""
    n = 96
    k = ipsf.kernel(radius=4)
    scene = np.full((n, n), 0.3)
    scene[40:56, 40:56] = 3.0
    pad = np.zeros((n, n))
    c = k.shape[0] // 2
    pad[: k.shape[0], : k.shape[1]] = k
    pad = np.roll(pad, (-c, -c), axis=(0, 1))
    blurred = np.fft.irfft2(np.fft.rfft2(scene) * np.fft.rfft2(pad), s=(n, n))
    capture = np.minimum(blurred, 1.0).astype(np.float32)
    free = ipsf.deblur(capture, k, noise_sigma=0.002, clip=False)
    clipped = ipsf.deblur(capture, k, noise_sigma=0.002)
    assert free.max() > 1.2
    assert clipped.max() <= 1.0
