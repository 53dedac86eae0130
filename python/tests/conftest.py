"""Shared fixtures: the `ipsf` command line to compare against, and the
repository's example files."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _find_cli():
    env = os.environ.get("IPSF_BIN")
    if env:
        return env
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "ipsf"
        if p.exists():
            return str(p)
    return shutil.which("ipsf")


@pytest.fixture(scope="session")
def cli():
    """Runs the `ipsf` binary (IPSF_BIN, else target/{release,debug}/ipsf);
    returns its CompletedProcess and fails the test when it exits non-zero."""
    exe = _find_cli()
    if exe is None:
        pytest.fail("no ipsf binary: build it (cargo build) or set IPSF_BIN")

    def run(*args, check=True):
        out = subprocess.run([exe, *map(str, args)], capture_output=True, text=True)
        if check and out.returncode != 0:
            raise AssertionError(f"ipsf {' '.join(map(str, args))} failed: {out.stderr}")
        return out

    return run


@pytest.fixture(scope="session")
def root():
    return ROOT


def cli_json(cli, *args):
    return json.loads(cli(*args).stdout)


def blurred_card(n=96, seed=3):
    """A deterministic test image: blocks of five grey levels plus a little
    noise, float32 in [0, 1]."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:n, 0:n]
    base = 0.15 + 0.7 * (((y // 11) * 7 + (x // 13) * 3) % 5) / 4.0
    return np.clip(base + rng.normal(0, 0.01, base.shape), 0, 1).astype(np.float32)


def blur_circular(sharp, k):
    """``sharp`` ((H, W) or (H, W, C), float64) blurred circularly by the
    odd kernel ``k`` (its centre moved to (0, 0)), by FFT."""
    h, w = sharp.shape[:2]
    pad = np.zeros((h, w))
    c = k.shape[0] // 2
    pad[: k.shape[0], : k.shape[1]] = k
    pad = np.roll(pad, (-c, -c), axis=(0, 1))
    H = np.fft.rfft2(pad)
    planes = sharp[..., None] if sharp.ndim == 2 else sharp
    out = np.stack([np.fft.irfft2(np.fft.rfft2(planes[..., i]) * H, s=(h, w))
                    for i in range(planes.shape[-1])], axis=-1)
    return out[..., 0] if sharp.ndim == 2 else out


def srgb_encode(lin):
    """IEC 61966-2-1 encoding (linear -> stored), for values in [0, 1]."""
    lin = np.asarray(lin, np.float64)
    return np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * np.power(lin, 1 / 2.4) - 0.055)


def srgb_decode(v):
    """IEC 61966-2-1 decoding (stored -> linear), for values in [0, 1]."""
    v = np.asarray(v, np.float64)
    return np.where(v <= 0.04045, v / 12.92, np.power((v + 0.055) / 1.055, 2.4))
