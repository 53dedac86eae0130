"""The Dask example on a small stack with a local cluster: every frame is
deblurred exactly as ipsf.deblur does it in this process."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import ipsf
from conftest import blurred_card

pytest.importorskip("dask.distributed")

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dask_deblur.py"


def test_dask_example_deblurs_each_frame(tmp_path):
    spec = importlib.util.spec_from_file_location("dask_deblur", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    frames = np.stack([blurred_card(48, seed=s) for s in range(4)])
    np.save(tmp_path / "stack.npy", frames)
    k = ipsf.kernel(radius=3)
    np.save(tmp_path / "k.npy", k)
    fps = mod.run(tmp_path / "stack.npy", tmp_path / "k.npy", tmp_path / "out", workers=2,
                  scheduler=None, threads=1, nsr=1e-2, noise_sigma=None, method=None)
    assert fps > 0
    for i in range(4):
        got = np.load(tmp_path / "out" / f"frame_{i:05d}.npy")
        np.testing.assert_array_equal(got, ipsf.deblur(frames[i], k, nsr=1e-2))
    assert not list((tmp_path / "out").glob(".*.tmp"))
