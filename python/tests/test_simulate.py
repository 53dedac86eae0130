"""ipsf.simulate against `ipsf simulate` on the same scene files."""

import json

import numpy as np
import pytest

import ipsf


@pytest.mark.parametrize("scene,size", [("static_uniform.toml", 64), ("moving_objects_sweep.toml", "72x64")])
def test_simulate_equals_cli(cli, root, tmp_path, scene, size):
    path = root / "examples" / scene
    cli("simulate", path, "--out", tmp_path, "--size", size, "--seed", 4)
    cap = ipsf.simulate(path, size=size, seed=4)
    for name in ("observed", "sharp", "kernel", "mu_map"):
        expected = np.load(tmp_path / f"{name}.npy")
        assert cap[name].dtype == expected.dtype, name
        np.testing.assert_array_equal(cap[name], expected, err_msg=name)
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert cap["meta"] == meta
    h, w = cap["observed"].shape
    assert (w, h) == ((64, 64) if size == 64 else (72, 64))
    assert cap["kernel"].sum() == pytest.approx(1.0, abs=1e-12)
    assert cap["meta"]["mu_max"] == pytest.approx(cap["mu_map"].max(), abs=1e-12)


def test_simulate_seed_changes_noise(root):
    path = root / "examples" / "static_uniform.toml"
    a = ipsf.simulate(path, size=48, seed=1)["observed"]
    b = ipsf.simulate(path, size=48, seed=1)["observed"]
    c = ipsf.simulate(path, size=48, seed=2)["observed"]
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0


def test_simulate_errors(root, tmp_path):
    with pytest.raises(OSError):
        ipsf.simulate(tmp_path / "none.toml")
    path = root / "examples" / "static_uniform.toml"
    for bad in (dict(size=0), dict(size="3xq"), dict(seed=-1), dict(noise_sigma=-0.1),
                dict(noise_sigma=float("nan"))):
        with pytest.raises(ValueError):
            ipsf.simulate(path, **bad)
    broken = tmp_path / "broken.toml"
    broken.write_text("seed = 1\n[texture]\nbuiltin = 'no-such-texture'\n")
    with pytest.raises((ValueError, OSError)):
        ipsf.simulate(broken)
