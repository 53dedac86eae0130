"""The photograph pipeline from Python against the command line on the same
files: ipsf.deblur (a path and an array of stored values; a radius, a kernel,
a camera file), read_image / write_image, target, calibrate and fit_noise;
and their one-line errors."""

import json
import warnings

import numpy as np
import pytest

import ipsf
from conftest import blur_circular, blurred_card, srgb_decode, srgb_encode

ROOT_CAMERA = "examples/cameras/paper_telecentric.toml"


def _max_diff(a, b):
    return float(np.max(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64))))


@pytest.fixture(scope="module")
def photo(tmp_path_factory):
    """A colour photograph stored sRGB-encoded as a 16-bit PNG, blurred by
    the IPSF of radius 3, with a few saturated pixels (stored value 1)."""
    d = tmp_path_factory.mktemp("photo")
    n = 72
    sharp = blurred_card(n).astype(np.float64)
    sharp = np.stack([sharp, sharp[::-1], sharp[:, ::-1]], axis=-1)
    lin = blur_circular(sharp, ipsf.kernel(radius=3))
    rng = np.random.default_rng(7)
    lin = lin + rng.normal(0, 0.004, lin.shape)
    lin[10:14, 20:26, :] = 1.2  # over-exposed: stored as 1, saturated
    stored = np.clip(srgb_encode(np.clip(lin, 0, None)), 0, 1)
    path = d / "photo.png"
    ipsf.write_image(path, stored)  # stored values, written as they are
    return path


def _cli_deblur(cli, tmp_path, src, *flags, out="cli.npy"):
    out = tmp_path / out
    res = cli("deblur", src, *flags, "--json", "--out", out)
    return out, json.loads(res.stdout)


@pytest.mark.parametrize(
    "kw,flags",
    [
        (dict(), []),
        (dict(nsr=1e-2), ["--nsr", "1e-2"]),
        (dict(mu=0.5, angle=30.0, method="wiener", noise_sigma=0.01),
         ["--mu", "0.5", "--angle", "30", "--method", "wiener", "--noise-sigma", "0.01"]),
        (dict(saturation=0.9, out_transfer="linear"), ["--saturation", "0.9", "--out-transfer", "linear"]),
        (dict(saturation="none", method="tv", noise_sigma=0.01),
         ["--saturation", "none", "--method", "tv", "--noise-sigma", "0.01"]),
        (dict(noise_weights=True), ["--noise-weights"]),
    ],
)
def test_deblur_radius_path_and_array_equal_cli(cli, tmp_path, photo, kw, flags):
    out, report = _cli_deblur(cli, tmp_path, photo, "--radius", "3", "--transfer", "srgb", *flags)
    expected = np.load(out)
    got, rep = ipsf.deblur(photo, radius=3, transfer="srgb", return_report=True, **kw)
    assert got.dtype == np.float32 and got.shape == expected.shape == (72, 72, 3)
    assert _max_diff(got, expected) <= 1e-6
    assert rep == report
    # The same stored values as an array: the same pipeline (Photo::from_stored).
    stored = ipsf.read_image(photo)
    got2, rep2 = ipsf.deblur(stored, radius=3, transfer="srgb", return_report=True, **kw)
    assert _max_diff(got2, expected) <= 1e-6
    assert rep2 == report
    got64 = ipsf.deblur(stored.astype(np.float64), radius=3, transfer="srgb", **kw)
    assert got64.dtype == np.float64
    assert _max_diff(got64, expected) <= 1e-6


def test_deblur_report_counts_saturated_pixels(photo):
    _, rep = ipsf.deblur(photo, radius=3, transfer="srgb", return_report=True)
    assert rep["saturated_px"] == 4 * 6 * 3
    assert rep["saturated_masked"] is True
    assert rep["kernel"]["source"] == "ipsf" and rep["kernel"]["radius_px"] == 3.0
    assert len(rep["noise"]) == 3 and all(n["estimated"] for n in rep["noise"])
    _, rep = ipsf.deblur(photo, radius=3, transfer="srgb", saturation="none", return_report=True)
    assert rep["saturated_px"] == 0


def test_deblur_camera_crop_equals_cli(cli, tmp_path, root):
    cam = root / ROOT_CAMERA
    sharp = blurred_card(128)[:96].astype(np.float64)
    k = ipsf.kernel(radius=22.9)  # about the camera's R = s_b T / 2 at its focus
    stored = np.clip(blur_circular(sharp, k), 0, 1).astype(np.float32)
    src = tmp_path / "in.npy"
    np.save(src, stored)
    out, report = _cli_deblur(cli, tmp_path, src, "--camera", cam, "--camera-crop", "100,120,128,96",
                              "--nsr", "1e-3")
    expected = np.load(out)
    assert report["kernel"]["source"] == "camera" and report["kernel"]["cells"] == [1, 1]
    for image in (src, stored, stored.astype(np.float64)):
        for crop in ((100, 120, 128, 96), "100,120,128,96"):
            got, rep = ipsf.deblur(image, camera=cam, camera_crop=crop, nsr=1e-3, return_report=True)
            assert got.shape == (96, 128)
            assert _max_diff(got, expected) <= 1e-6
            assert rep == report
    # At another depth: the CLI's kernel there.
    out, report = _cli_deblur(cli, tmp_path, src, "--camera", cam, "--camera-crop", "100,120,128,96",
                              "--depth-mm", "61", "--nsr", "1e-3", out="d.npy")
    got, rep = ipsf.deblur(src, camera=cam, camera_crop=(100, 120, 128, 96), depth_mm=61.0,
                           nsr=1e-3, return_report=True)
    assert _max_diff(got, np.load(out)) <= 1e-6 and rep == report


def test_deblur_perspective_camera_kernel_field_equals_cli(cli, tmp_path, root):
    # A thin lens swept toward the scene: a kernel field over the frame.
    cam = root / "examples" / "cameras" / "thin_camera_sweep.toml"
    sharp = blurred_card(128)[:96].astype(np.float64)
    stored = np.clip(blur_circular(sharp, ipsf.kernel(radius=16.7)), 0, 1).astype(np.float32)
    src = tmp_path / "in.npy"
    np.save(src, stored)
    out, report = _cli_deblur(cli, tmp_path, src, "--camera", cam, "--camera-crop", "256,192,128,96",
                              "--nsr", "1e-2")
    expected = np.load(out)
    assert report["kernel"]["cells"] != [1, 1]
    for image in (src, stored):
        got, rep = ipsf.deblur(image, camera=cam, camera_crop="256,192,128,96", nsr=1e-2,
                               return_report=True)
        assert _max_diff(got, expected) <= 1e-6
        assert rep == report


def test_deblur_kernel_file_and_array_equal_cli(cli, tmp_path):
    sharp = blurred_card(80).astype(np.float64)
    k = ipsf.kernel(radius=4, mu=0.3, angle=45)
    stored = np.clip(blur_circular(sharp, k), 0, 1).astype(np.float32)
    src, kp = tmp_path / "in.npy", tmp_path / "k.npy"
    np.save(src, stored)
    np.save(kp, 3.0 * k)  # not normalised: a warning, then the same numbers
    out, report = _cli_deblur(cli, tmp_path, src, "--kernel", kp)
    expected = np.load(out)
    assert report["kernel"]["normalised_from"] == pytest.approx(3.0)
    with pytest.warns(UserWarning, match="normalised to 1"):
        got, rep = ipsf.deblur(src, kp, return_report=True)
    assert _max_diff(got, expected) <= 1e-6 and rep == report
    with pytest.warns(UserWarning, match="normalised to 1"):
        got, rep = ipsf.deblur(stored, 3.0 * k, return_report=True)
    assert _max_diff(got, expected) <= 1e-6
    assert rep["kernel"].pop("name") == "kernel"
    report["kernel"].pop("name")
    assert rep == report


def test_deblur_warns_for_mu_above_one(photo):
    with pytest.warns(UserWarning, match="mu reaches 1.200 > 1"):
        ipsf.deblur(photo, radius=3, mu=1.2, transfer="srgb", nsr=1e-2)


def test_deblur_output_written_as_the_cli_writes_it(cli, tmp_path, photo):
    for ext in ("png", "tif"):
        cli_out = tmp_path / f"cli.{ext}"
        cli("deblur", photo, "--radius", "3", "--transfer", "srgb", "--nsr", "1e-2",
            "--out", cli_out)
        lin = ipsf.deblur(photo, radius=3, transfer="srgb", out_transfer="linear", nsr=1e-2)
        py_out = tmp_path / f"py.{ext}"
        ipsf.write_image(py_out, lin, transfer="srgb")
        assert py_out.read_bytes() == cli_out.read_bytes(), ext


def test_read_image_is_the_clis_decoding(cli, tmp_path, photo):
    # `ipsf deblur` with a 1 x 1 unit kernel and nsr 0 writes its linear
    # input back (to FFT rounding): the command line's own decoding.
    np.save(tmp_path / "delta.npy", np.ones((1, 1)))
    for t in ("srgb", "gamma:2.2", "linear"):
        out = tmp_path / "dec.npy"
        cli("deblur", photo, "--kernel", tmp_path / "delta.npy", "--nsr", "0", "--transfer", t,
            "--out-transfer", "linear", "--saturation", "none", "--out", out)
        got = ipsf.read_image(photo, transfer=t)
        assert got.dtype == np.float32 and got.shape == (72, 72, 3)
        assert _max_diff(got, np.load(out)) <= 1e-6, t
    stored = ipsf.read_image(photo)
    np.testing.assert_allclose(ipsf.read_image(photo, "srgb"), srgb_decode(stored), atol=1e-6)


def test_read_image_reads_dng_as_the_cli_does(cli, tmp_path, root):
    # The wheel is built with DNG input (README, "Python"): a CFA mosaic, a
    # LinearRaw file and a lossy one decode to the command line's linear
    # camera RGB, read
    # back through `ipsf deblur` with a 1 x 1 unit kernel and nsr 0.
    np.save(tmp_path / "delta.npy", np.ones((1, 1)))
    for name in ("rggb", "linear_raw", "lossy_linear_raw"):
        src = root / "crates" / "ipsf-core" / "tests" / "data" / "dng" / f"{name}.dng"
        out = tmp_path / f"{name}.npy"
        cli("deblur", src, "--kernel", tmp_path / "delta.npy", "--nsr", "0",
            "--saturation", "none", "--no-clip", "--out", out)
        got = ipsf.read_image(src)
        assert got.dtype == np.float32 and got.ndim == 3 and got.shape[2] == 3, name
        assert _max_diff(got, np.load(out)) <= 1e-6, name


def test_sensor_noise_of_a_dng_as_the_cli_gives_it(cli, tmp_path, root):
    # full_well / read_noise (README, "Deblurring", step 4): the sensor's
    # noise on the raw scale, carried through the DNG's white balance: each
    # channel reports full well / gain and read noise x gain, as
    # --full-well / --read-noise do, with the same image.
    src = root / "crates" / "ipsf-core" / "tests" / "data" / "dng" / "rggb.dng"
    out, report = _cli_deblur(cli, tmp_path, src, "--radius", "2",
                              "--full-well", "2000", "--read-noise", "0.003")
    got, rep = ipsf.deblur(src, radius=2, full_well=2000, read_noise=0.003,
                           return_report=True)
    assert _max_diff(got, np.load(out)) <= 1e-6
    assert rep["noise"] == report["noise"]
    for n in rep["noise"]:
        assert n["estimated"] is False
        gain = 2000 / n["full_well_e"]
        assert gain >= 1 - 1e-6
        assert n["read_noise"] == pytest.approx(0.003 * gain, rel=1e-6)
    with pytest.raises(ValueError, match="full_well: needs read_noise too"):
        ipsf.deblur(src, radius=2, full_well=2000)
    with pytest.raises(ValueError, match="does not apply with noise_sigma"):
        ipsf.deblur(src, radius=2, full_well=2000, read_noise=0.0, noise_sigma=0.01)


def test_read_image_matches_what_simulate_writes(cli, tmp_path, root):
    cli("simulate", root / "examples" / "static_uniform.toml", "--out", tmp_path, "--size", 48)
    png = ipsf.read_image(tmp_path / "observed.png")
    npy = np.load(tmp_path / "observed.npy")
    assert png.shape == npy.shape and png.dtype == np.float32
    assert _max_diff(png, np.clip(npy, 0, 1)) <= 0.5 / 65535 + 1e-7
    np.testing.assert_array_equal(ipsf.read_image(tmp_path / "observed.npy"), npy)


def test_write_image_round_trips(tmp_path):
    rng = np.random.default_rng(1)
    x = rng.random((20, 30, 3)).astype(np.float32)
    ipsf.write_image(tmp_path / "x.npy", x)
    np.testing.assert_array_equal(np.load(tmp_path / "x.npy"), x)
    ipsf.write_image(tmp_path / "x.png", x)
    assert _max_diff(ipsf.read_image(tmp_path / "x.png"), x) <= 0.5 / 65535 + 1e-7
    ipsf.write_image(tmp_path / "s.tif", x[..., 0].astype(np.float64), transfer="srgb")
    back = ipsf.read_image(tmp_path / "s.tif", transfer="srgb")
    assert back.shape == (20, 30)
    # One 16-bit step of sRGB is at most 2.4 / 65535 in linear light.
    assert _max_diff(back, x[..., 0]) <= 2.5 / 65535
    with pytest.warns(UserWarning, match="clipped 1 of 600 values"):
        y = x[..., 0].copy()
        y[0, 0] = 1.5
        ipsf.write_image(tmp_path / "c.png", y)


@pytest.mark.parametrize("size,flags", [((150, 112), ["--size", "150x112", "--seed", "9"]),
                                        ("150x112", ["--size", "150x112", "--seed", "9"]),
                                        (None, [])])
def test_target_equals_cli(cli, tmp_path, size, flags):
    cli("target", "--out", tmp_path / "t.png", *flags)
    expected = ipsf.read_image(tmp_path / "t.png")
    got = ipsf.target() if size is None else ipsf.target(size, seed=9)
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, expected)
    assert set(np.unique(got)) == {0.0, 1.0}


def _calibration_shot(cells, px_per_cell=2, frame=(350, 280), radius=3.0, seed=3):
    """A shot of the target: cells at `px_per_cell` px each, centred in the
    frame on a grey background, blurred by the IPSF of `radius`, lit (print
    reflectances 0.04 and 0.88, stray light), Poisson-Gaussian noise;
    linear values."""
    w, h = frame
    up = np.kron(cells.astype(np.float64), np.ones((px_per_cell, px_per_cell)))
    scene = np.full((h, w), 0.6)
    y0, x0 = (h - up.shape[0]) // 2, (w - up.shape[1]) // 2
    scene[y0:y0 + up.shape[0], x0:x0 + up.shape[1]] = up
    z = blur_circular(scene, ipsf.kernel(radius=radius))
    lin = 0.9 * (0.04 + 0.84 * z) + 0.02
    rng = np.random.default_rng(seed)
    full_well = 8000.0
    v = rng.poisson(lin * full_well) / full_well + rng.normal(0, 0.002, lin.shape)
    return np.clip(v, 0, 1)


def test_calibrate_equals_cli(cli, tmp_path):
    cells = ipsf.target((150, 112), seed=9)
    cli("target", "--out", tmp_path / "t.png", "--size", "150x112", "--seed", "9")
    shot = tmp_path / "shot.png"
    ipsf.write_image(shot, _calibration_shot(cells), transfer="srgb")  # 16-bit sRGB PNG
    res = cli("calibrate", shot, "--target", tmp_path / "t.png", "--out", tmp_path / "k.npy",
              "--size", "25", "--transfer", "srgb", "--json")
    report = json.loads(res.stdout)
    expected = np.load(tmp_path / "k.npy")
    k, rep = ipsf.calibrate(shot, tmp_path / "t.png", size=25, transfer="srgb")
    assert k.dtype == np.float64 and k.shape == (25, 25)
    assert _max_diff(k, expected) <= 1e-12
    assert rep == report
    # Arrays: the shot's stored values and the target's cells.
    k2, rep2 = ipsf.calibrate(ipsf.read_image(shot), cells, size=25, transfer="srgb")
    assert _max_diff(k2, expected) <= 1e-12
    assert rep2 == report
    # It measured the blur: the kernel is close to the IPSF of R = 3, and so
    # is the model fit's largest blur radius (a static IPSF fixes only
    # R (1 + |F|): radii uniform on [0, R] for (R, 0) and for (R / 2, 1)).
    m = rep["model"]
    assert m["radius_px"] * (1 + m["focus_offset"]) == pytest.approx(3.0, abs=0.6)
    assert k.sum() == pytest.approx(1.0, abs=1e-9) and k.min() >= 0
    true = np.zeros((25, 25))
    kt = ipsf.kernel(radius=3.0)
    c = (25 - kt.shape[0]) // 2
    true[c:c + kt.shape[0], c:c + kt.shape[1]] = kt
    assert np.abs(k - true).sum() < 0.3


def test_calibrate_errors(tmp_path):
    cells = ipsf.target((150, 112), seed=9)
    shot = _calibration_shot(cells)
    with pytest.raises(ValueError, match="swapped"):
        ipsf.calibrate(cells, shot)
    with pytest.raises(ValueError, match="does not show this target"):
        ipsf.calibrate(shot, ipsf.target((150, 112), seed=10))
    with pytest.raises(ValueError, match="target not found"):
        ipsf.calibrate(np.full((280, 350), 0.5), cells)
    with pytest.raises(ValueError, match="size"):
        ipsf.calibrate(shot, cells, size=24)
    with pytest.raises(ValueError, match="not an ipsf target"):
        ipsf.calibrate(shot, np.full((112, 150), 0.5))
    with pytest.raises(FileNotFoundError):
        ipsf.calibrate(tmp_path / "none.png", cells)


def _poisson_gaussian(shape, full_well, read_noise, seed=0):
    """A smooth image (a ramp with a gentle bump, 0.05 to 0.9) with
    Poisson-Gaussian noise of the given full well and read noise."""
    h, w = shape[:2]
    y, x = np.mgrid[0:h, 0:w] / np.array([h, w]).reshape(2, 1, 1)
    clean = 0.05 + 0.8 * x + 0.05 * np.sin(3 * y)
    if len(shape) == 3:
        clean = np.stack([clean * (1 - 0.1 * c) for c in range(shape[2])], axis=-1)
    rng = np.random.default_rng(seed)
    return (rng.poisson(clean * full_well) / full_well
            + rng.normal(0, read_noise, clean.shape)).astype(np.float32)


def test_fit_noise_recovers_the_full_well(tmp_path):
    img = _poisson_gaussian((512, 512), full_well=4000, read_noise=0.004)
    fit = ipsf.fit_noise(img)
    assert set(fit) == {"a", "b", "full_well_e", "read_noise", "rms_sigma", "sigma", "sigma_range"}
    assert fit["full_well_e"][0] == pytest.approx(4000, rel=0.10)
    assert fit["a"][0] == pytest.approx(1 / fit["full_well_e"][0])
    assert fit["read_noise"][0] == pytest.approx(0.004, rel=0.3)
    assert fit["rms_sigma"][0] == fit["sigma"][0]
    # The same fit the pipeline makes (and reports) when deblurring.
    _, rep = ipsf.deblur(img, radius=2, return_report=True)
    assert rep["noise"][0]["full_well_e"] == fit["full_well_e"][0]
    assert rep["noise"][0]["sigma"] == fit["sigma"][0]
    # A path gives the same numbers; a colour image one fit per channel.
    np.save(tmp_path / "n.npy", img)
    assert ipsf.fit_noise(tmp_path / "n.npy") == fit
    colour = ipsf.fit_noise(_poisson_gaussian((256, 256, 3), full_well=9000, read_noise=0.002))
    assert len(colour["full_well_e"]) == 3
    for f in colour["full_well_e"]:
        assert f == pytest.approx(9000, rel=0.15)


def test_fit_noise_of_a_simulated_capture(root):
    cap = ipsf.simulate(root / "examples" / "static_uniform.toml", size=256, seed=2)
    fit = ipsf.fit_noise(cap["observed"])
    assert np.isfinite(fit["sigma"][0]) and fit["sigma"][0] > 0


def test_fit_noise_too_small_falls_back():
    fit = ipsf.fit_noise(np.full((6, 6), 0.5, np.float32))
    assert fit["a"] == [None] and fit["full_well_e"] == [None]
    assert fit["sigma"][0] == pytest.approx(0.0, abs=1e-9)


# --- bad input: one-line exceptions of the documented types, never a crash ---

_OK = np.full((32, 32), 0.5, np.float32)


@pytest.mark.parametrize(
    "args,kw,exc,match",
    [
        ((_OK,), {}, ValueError, "exactly one of kernel, radius or camera.*none"),
        ((_OK, np.ones((1, 1))), dict(radius=3), ValueError, "kernel and radius"),
        ((_OK,), dict(radius=3, camera=ROOT_CAMERA), ValueError, "radius and camera"),
        ((_OK, np.ones((1, 1))), dict(mu=0.5), ValueError, "mu: applies with radius only"),
        ((_OK,), dict(radius=3, depth_mm=60), ValueError, "depth_mm: applies with camera only"),
        ((_OK,), dict(radius=3, camera_crop="0,0,32,32"), ValueError, "camera_crop"),
        ((_OK,), dict(radius=-1), ValueError, "radius: must be > 0"),
        ((_OK,), dict(radius=float("nan")), ValueError, "radius: must be a finite"),
        ((_OK,), dict(radius=3, angle=10), ValueError, "angle: needs mu"),
        ((_OK,), dict(radius=3, focus_offset=1.5), ValueError, "focus_offset"),
        ((_OK,), dict(radius=40), ValueError, "larger than the image"),
        ((_OK,), dict(camera=ROOT_CAMERA, camera_crop="1,2,3"), ValueError, "camera_crop"),
        ((_OK,), dict(camera=ROOT_CAMERA, camera_crop=(0, 0, -32, 32)), ValueError, "camera_crop"),
        ((_OK,), dict(camera=ROOT_CAMERA, camera_crop=(0, 0, 32)), ValueError, "camera_crop"),
        ((_OK,), dict(camera=ROOT_CAMERA), ValueError, "512 x 512"),
        ((_OK,), dict(camera=ROOT_CAMERA, camera_crop=(500, 0, 32, 32)), ValueError, "outside"),
        ((_OK,), dict(camera=ROOT_CAMERA, camera_crop=(0, 0, 32, 32), depth_mm=-5), ValueError,
         "depth_mm"),
        ((_OK,), dict(camera="no/such/camera.toml"), FileNotFoundError, "camera.toml"),
        ((_OK,), dict(radius=3, transfer="srgbx"), ValueError, "transfer"),
        ((_OK,), dict(radius=3, out_transfer="gamma:-1"), ValueError, "out_transfer"),
        ((_OK,), dict(radius=3, saturation=1.5), ValueError, "saturation"),
        ((_OK,), dict(radius=3, saturation=True), TypeError, "saturation"),
        ((_OK,), dict(radius=3, nsr=1e-2, noise_sigma=0.01), ValueError, "nsr"),
        ((_OK,), dict(radius=3, noise_sigma=-1), ValueError, "noise_sigma"),
        ((_OK,), dict(radius="3"), TypeError, "radius"),
        ((_OK,), dict(radius=3, method=1), TypeError, "method"),
        ((_OK,), dict(radius=3, iterations=2.5), TypeError, "iterations"),
        ((_OK,), dict(radius=3, camera_crop=3.5), TypeError, "camera_crop"),
        ((_OK,), dict(radius=3, return_report="yes"), TypeError, "return_report"),
        ((None,), dict(radius=3), TypeError, "image"),
        ((42,), dict(radius=3), TypeError, "image"),
        ((np.array(["a", "b"]),), dict(radius=3), TypeError, "image"),
        ((np.zeros((0, 5), np.float32),), dict(radius=3), ValueError, "empty"),
        ((np.zeros((8, 8, 0), np.float32),), dict(radius=3), ValueError, "empty"),
        ((np.full((32, 32), np.inf, np.float32),), dict(radius=3), ValueError, "finite"),
        ((np.full((32, 32), 1e300),), dict(radius=3), ValueError, "finite"),
        ((_OK, np.zeros((3, 3))), {}, ValueError, "sum"),
        ((_OK, -ipsf.kernel(radius=2)), {}, ValueError, "kernel"),
        ((_OK, np.ones((2, 3))), {}, ValueError, "odd square"),
        ((_OK, np.ones((5000, 1))), {}, ValueError, "kernel side limit"),
        ((_OK, "no/such/k.npy"), {}, FileNotFoundError, "k.npy"),
        (("no/such/photo.png",), dict(radius=3), FileNotFoundError, "photo.png"),
        (("photo.gif",), dict(radius=3), ValueError, "unknown image file extension"),
    ],
)
def test_deblur_bad_input(args, kw, exc, match, root, monkeypatch):
    monkeypatch.chdir(root)
    with pytest.raises(exc, match=match) as e:
        ipsf.deblur(*args, **kw)
    assert "\n" not in str(e.value)


def test_a_folder_is_an_os_error(tmp_path):
    (tmp_path / "dir.png").mkdir()
    for f in (lambda p: ipsf.deblur(p, radius=3), ipsf.read_image, ipsf.fit_noise,
              lambda p: ipsf.write_image(p, _OK), lambda p: ipsf.deblur(_OK, p),
              lambda p: ipsf.deblur(_OK, camera=p), lambda p: ipsf.calibrate(p, _OK)):
        for p in (tmp_path, tmp_path / "dir.png"):
            with pytest.raises(IsADirectoryError, match="folder"):
                f(p)


def test_over_the_pixel_limit_is_refused_before_any_copy():
    max_pixels = ipsf._limits()[0]
    side = int(np.sqrt(max_pixels)) + 1
    # A broadcast view: copying it would need side^2 * 4 bytes (over 1.6 GB).
    huge = np.broadcast_to(np.float32(0.5), (side, side))
    huge64 = np.broadcast_to(0.5, (side, side, 3))
    for f in (lambda a: ipsf.deblur(a, radius=3), lambda a: ipsf.deblur(a, radius=-1),
              ipsf.fit_noise, lambda a: ipsf.write_image("x.npy", a),
              lambda a: ipsf.psnr(a, a), lambda a: ipsf.calibrate(a, _OK)):
        for a in (huge, huge64):
            with pytest.raises(ValueError, match="exceeds the limit"):
                f(a)


def test_read_write_target_fit_noise_bad_input(tmp_path):
    cases = [
        (lambda: ipsf.read_image(tmp_path / "none.png"), FileNotFoundError),
        (lambda: ipsf.read_image(tmp_path / "x.txt"), ValueError),
        (lambda: ipsf.read_image(3), TypeError),
        (lambda: ipsf.read_image(tmp_path / "x.png", transfer="log"), ValueError),
        (lambda: ipsf.write_image(tmp_path / "x.jpg", _OK), ValueError),
        (lambda: ipsf.write_image(tmp_path / "x.png", np.zeros((4, 4, 4), np.float32)), ValueError),
        (lambda: ipsf.write_image(tmp_path / "x.png", np.zeros((4, 4), np.int32)), ValueError),
        (lambda: ipsf.write_image(tmp_path / "x.png", "not an array"), TypeError),
        (lambda: ipsf.write_image(tmp_path / "no" / "dir" / "x.png", _OK), FileNotFoundError),
        (lambda: ipsf.target((10, 10)), ValueError),
        (lambda: ipsf.target((150, 112), seed=-1), ValueError),
        (lambda: ipsf.target((150, 112), seed=1.5), TypeError),
        (lambda: ipsf.target("axb"), ValueError),
        (lambda: ipsf.fit_noise(np.zeros(5, np.float32)), ValueError),
        (lambda: ipsf.fit_noise({"a": 1}), TypeError),
        (lambda: ipsf.calibrate(_OK, _OK, size=3.0), TypeError),
        (lambda: ipsf.calibrate(_OK, _OK, transfer="srgb2"), ValueError),
    ]
    for f, exc in cases:
        with pytest.raises(exc) as e:
            f()
        assert "\n" not in str(e.value)
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "x.jpg").exists()


def test_non_native_byte_order_and_strided_arrays(photo):
    stored = ipsf.read_image(photo)
    expected = ipsf.deblur(stored, radius=3, transfer="srgb", nsr=1e-2)
    big_endian = stored.astype(">f4")
    np.testing.assert_array_equal(ipsf.deblur(big_endian, radius=3, transfer="srgb", nsr=1e-2),
                                  expected)
    # A strided view (every other column of a wider array) gives the
    # numbers of its contiguous copy.
    wide = np.repeat(stored, 2, axis=1)[:, ::2]
    np.testing.assert_array_equal(ipsf.deblur(wide, radius=3, transfer="srgb", nsr=1e-2),
                                  expected)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ipsf.deblur(stored, radius=3, transfer="srgb", nsr=1e-2)
