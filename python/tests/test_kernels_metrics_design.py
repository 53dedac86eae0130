"""The kernel, metric and design functions against the command line on the
same inputs, against closed forms and symmetries, and their errors."""

import math

import numpy as np
import pytest

import ipsf
from conftest import blurred_card, cli_json


def test_readme_one_liner():
    assert ipsf.kernel(radius=10).sum() == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(
    "kw,flags",
    [
        (dict(radius=6.0), ["--radius", "6"]),
        (dict(radius=5.0, mu=0.7, angle=30.0), ["--radius", "5", "--mu", "0.7", "--angle", "30"]),
        (dict(radius=4.0, focus_offset=-0.5, size=15), ["--radius", "4", "--focus-offset=-0.5", "--size", "15"]),
        (dict(radius=4.0, mu=0.5, method="numeric"), ["--radius", "4", "--mu", "0.5", "--method", "numeric"]),
    ],
)
def test_kernel_equals_cli(cli, tmp_path, kw, flags):
    out = tmp_path / "k.npy"
    cli("kernel", *flags, "--out", out)
    expected = np.load(out)
    got = ipsf.kernel(**kw)
    assert got.dtype == np.float64
    assert got.shape == expected.shape
    np.testing.assert_array_equal(got, expected)


def test_static_kernel_symmetry_and_closed_form():
    r = 8.0
    k = ipsf.kernel(radius=r)
    n = k.shape[0]
    assert n % 2 == 1 and k.shape == (n, n)
    assert k.sum() == pytest.approx(1.0, abs=1e-12)
    # A static point's IPSF is radially symmetric: the array is symmetric
    # under transposition and both flips (to rounding).
    np.testing.assert_allclose(k, k.T, atol=1e-15)
    np.testing.assert_allclose(k, k[::-1, :], atol=1e-15)
    np.testing.assert_allclose(k, k[:, ::-1], atol=1e-15)
    # Away from the centre the pixel integral is close to the pointwise
    # closed form k(r) = (1/(pi R)) (1/r - 1/R) times the pixel area; at
    # (0, 4) px its curvature term is below 1 %.
    c = n // 2
    pointwise = (1.0 / (math.pi * r)) * (1.0 / 4.0 - 1.0 / r)
    assert k[c, c + 4] == pytest.approx(pointwise, rel=1e-2)


def test_levin_kernel_equals_cli_and_support(cli, tmp_path):
    out = tmp_path / "l.npy"
    cli("kernel", "--levin", "--max-speed", "16", "--out", out)
    got = ipsf.levin_kernel(max_speed=16.0)
    np.testing.assert_array_equal(got, np.load(out))
    # docs/CONVENTIONS.md: for a static object the support is [-a/4, 0] on the centre row.
    c = got.shape[0] // 2
    row = got[c]
    assert got.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.abs(got).sum() - np.abs(row).sum() == pytest.approx(0.0, abs=1e-12)
    nz = np.nonzero(row > 0)[0] - c
    assert nz.min() == -4 and nz.max() == 0


def test_mu_above_one_warns():
    with pytest.warns(UserWarning, match="mu = 1.5 > 1"):
        ipsf.kernel(radius=3, mu=1.5)


@pytest.mark.parametrize(
    "kw",
    [
        dict(radius=-1.0),
        dict(radius=float("nan")),
        dict(radius=5.0, size=8),
        dict(radius=5.0, size=-3),
        dict(radius=5.0, focus_offset=2.0),
        dict(radius=5.0, method="spline"),
        dict(radius=1e300),
        dict(radius=5.0, size=10**9 + 1),
    ],
)
def test_kernel_bad_values_raise_value_error(kw):
    with pytest.raises(ValueError):
        ipsf.kernel(**kw)


def test_levin_bad_values_raise_value_error():
    with pytest.raises(ValueError):
        ipsf.levin_kernel(max_speed=0.0)
    with pytest.raises(ValueError):
        ipsf.levin_kernel(max_speed=float("inf"))


def test_metrics_equal_cli_and_definition(cli, tmp_path):
    ref = blurred_card(64)
    rng = np.random.default_rng(5)
    test = np.clip(ref + rng.normal(0, 0.02, ref.shape), 0, 1).astype(np.float32)
    np.save(tmp_path / "r.npy", ref)
    np.save(tmp_path / "t.npy", test)
    j = cli_json(cli, "metrics", tmp_path / "r.npy", tmp_path / "t.npy", "--json")
    p = ipsf.psnr(ref, test)
    s = ipsf.ssim(ref, test)
    assert p == j["psnr"]
    assert s == j["ssim"]
    # PSNR's definition with data range 1, MSE in float64.
    mse = np.mean((ref.astype(np.float64) - test.astype(np.float64)) ** 2)
    assert p == pytest.approx(10 * math.log10(1.0 / mse), abs=1e-9)
    # float64 input gives the same numbers (the computation is float32).
    assert ipsf.psnr(ref.astype(np.float64), test.astype(np.float64)) == p
    assert ipsf.ssim(ref, ref) == pytest.approx(1.0, abs=1e-12)
    assert ipsf.psnr(ref, ref) == math.inf


def test_metrics_colour_is_mean_of_channels():
    rng = np.random.default_rng(9)
    a = rng.random((32, 40, 3)).astype(np.float32)
    b = np.clip(a + rng.normal(0, 0.05, a.shape), 0, 1).astype(np.float32)
    per = [ipsf.ssim(a[..., c], b[..., c]) for c in range(3)]
    assert ipsf.ssim(a, b) == pytest.approx(np.mean(per), abs=1e-12)


def test_metric_errors():
    a = np.zeros((20, 20), np.float32)
    with pytest.raises(ValueError):
        ipsf.psnr(a, np.zeros((20, 21), np.float32))
    with pytest.raises(ValueError):
        ipsf.psnr(a, np.zeros((20, 20), np.int32))
    with pytest.raises(ValueError):
        ipsf.ssim(a, np.full((20, 20), np.nan, np.float32))
    with pytest.raises(ValueError):
        ipsf.ssim(np.zeros(5, np.float32), np.zeros(5, np.float32))


def test_design_equals_cli(cli, root):
    cam = root / "examples" / "cameras" / "paper_telecentric.toml"
    j = cli_json(cli, "design", cam, "--json", "--max-speed-px-per-s", "30")
    d = ipsf.design(cam, max_speed_px_per_s=30.0)
    assert d == j


def test_design_errors(root, tmp_path):
    with pytest.raises(OSError):
        ipsf.design(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[lens]\nkind = 'telecentric'\n")
    with pytest.raises((ValueError, OSError)):
        ipsf.design(bad)
    cam = root / "examples" / "cameras" / "paper_telecentric.toml"
    with pytest.raises(ValueError):
        ipsf.design(cam, max_speed_px_per_s=-1.0)


def test_threads_setting():
    ipsf.set_num_threads(1)
    assert ipsf.get_num_threads() == 1
    k1 = ipsf.kernel(radius=7, mu=0.3, angle=10)
    ipsf.set_num_threads(2)
    assert ipsf.get_num_threads() == 2
    np.testing.assert_array_equal(k1, ipsf.kernel(radius=7, mu=0.3, angle=10))
    with pytest.raises(ValueError):
        ipsf.set_num_threads(-1)
    ipsf.set_num_threads(0)
