"""Focus-sweep imaging with the integrated PSF (IPSF), from Python.

The functions here are the ``ipsf`` command line's, on NumPy arrays, with
the same conventions (see the project's DESIGN.md):

- images are ``(H, W)`` or ``(H, W, 3)`` arrays of linear intensities in
  [0, 1], float32 or float64; results keep the shape, and a float64 input
  gives a float64 result (the computation runs in float32, as the command
  line's does, so both give the same numbers);
- a kernel is an odd ``N x N`` float64 array summing to 1 whose centre
  element is the point's position at its focus time, each element the
  integral over its pixel's square;
- angles are degrees counter-clockwise on screen (90 points up); radii and
  speeds are sensor pixels.

Errors raise ``ValueError`` (bad values) or ``OSError`` (files) with the
command line's one-line message. Long calls release the GIL;
:func:`set_num_threads` sets how many threads ipsf itself uses.
"""

from __future__ import annotations

import json
import os
import warnings
from typing import Any, Optional, Union

import numpy as np

from . import _native

__all__ = [
    "kernel",
    "levin_kernel",
    "psnr",
    "ssim",
    "design",
    "simulate",
    "deblur",
    "set_num_threads",
    "get_num_threads",
]

PathLike = Union[str, "os.PathLike[str]"]


def _float_image(a: Any, name: str) -> np.ndarray:
    """``a`` as a C-ordered float32 array; ValueError for other dtypes."""
    arr = np.asarray(a)
    if arr.dtype not in (np.float32, np.float64):
        raise ValueError(f"{name}: must be a float32 or float64 array, got {arr.dtype}")
    if arr.ndim not in (2, 3):
        raise ValueError(
            f"{name}: must be a 2-D (H, W) or 3-D (H, W, C) array, got {arr.ndim} dimensions"
        )
    return np.ascontiguousarray(arr, dtype=np.float32)


def _float_kernel(k: Any) -> np.ndarray:
    arr = np.asarray(k)
    if arr.dtype not in (np.float32, np.float64):
        raise ValueError(f"kernel: must be a float32 or float64 array, got {arr.dtype}")
    if arr.ndim != 2:
        raise ValueError(f"kernel: must be a 2-D array, got {arr.ndim} dimensions")
    return np.ascontiguousarray(arr, dtype=np.float64)


def _like(result: np.ndarray, template: np.ndarray) -> np.ndarray:
    """``result`` in the dtype of the caller's array."""
    return result.astype(template.dtype, copy=False)


def set_num_threads(n: int) -> None:
    """Use ``n`` threads for ipsf's own work (0: one per core).

    A process-per-core engine (Dask's process or distributed workers with
    one thread each, Ray) should set 1, so the machine is not oversubscribed.
    """
    if int(n) < 0:
        raise ValueError(f"n: must be >= 0, got {n}")
    _native.set_num_threads(int(n))


def get_num_threads() -> int:
    """The number of threads ipsf's calls use now."""
    return _native.get_num_threads()


def kernel(
    radius: float,
    mu: float = 0.0,
    angle: float = 0.0,
    focus_offset: float = 0.0,
    size: Optional[int] = None,
    method: str = "analytic",
) -> np.ndarray:
    """The IPSF of a point moving linearly on the sensor (``ipsf kernel``).

    ``radius`` is R = s_b T / 2 in px, ``mu`` the speed ratio s_m / s_b,
    ``angle`` the direction of motion in degrees, ``focus_offset`` the focus
    time as a fraction of the half exposure in [-1, 1]. ``size`` is the odd
    side (default: the whole support); a size that cuts the support gives a
    kernel renormalised to sum 1 and a warning with the fraction cut.
    ``method`` is ``"analytic"`` (closed form, exactly pixel-integrated) or
    ``"numeric"`` (time integral of exact pill boxes). Returns float64.
    """
    if mu > 1.0:
        warnings.warn(
            f"mu = {mu} > 1: the blur centre leaves the blur disc; a capture with this "
            "motion cannot be deblurred well with the static kernel",
            stacklevel=2,
        )
    return _native.kernel(float(radius), float(mu), float(angle), float(focus_offset),
                          None if size is None else int(size), str(method))


def levin_kernel(
    max_speed: float,
    object_speed: float = 0.0,
    radius_static: float = 0.0,
    size: Optional[int] = None,
) -> np.ndarray:
    """Levin et al.'s parabolic camera-motion kernel (``ipsf kernel --levin``).

    ``max_speed`` is the largest horizontal object speed covered, in px per
    exposure; ``object_speed`` the object's speed along +x; ``radius_static``
    the radius of a static depth pill box (0: none). Returns float64.
    """
    return _native.levin_kernel(float(max_speed), float(object_speed), float(radius_static),
                                None if size is None else int(size))


def psnr(reference: Any, test: Any) -> float:
    """PSNR in dB, data range 1, one MSE over all channels (scikit-image's
    ``peak_signal_noise_ratio``); ``inf`` for identical images."""
    return _native.psnr(_float_image(reference, "reference"), _float_image(test, "test"))


def ssim(reference: Any, test: Any) -> float:
    """Mean SSIM (Wang et al. 2004; 11 x 11 Gaussian window, sigma 1.5,
    K1 = 0.01, K2 = 0.03, data range 1; colour: mean of the channels),
    as scikit-image's ``structural_similarity(..., gaussian_weights=True,
    sigma=1.5, use_sample_covariance=False, data_range=1)``."""
    return _native.ssim(_float_image(reference, "reference"), _float_image(test, "test"))


def design(
    camera_path: PathLike,
    max_speed_px_per_s: Optional[float] = None,
    depth_mm: Optional[float] = None,
) -> dict:
    """The design quantities of a camera file: ``ipsf design CAMERA --json``
    as a dict (s_b, R, the focus range, speed limits, for a perspective lens
    the mu map summary, and with ``max_speed_px_per_s`` the sweep needed)."""
    return json.loads(_native.design_json(os.fspath(camera_path), max_speed_px_per_s, depth_mm))


def simulate(
    scene_path: PathLike,
    seed: Optional[int] = None,
    noise_sigma: Optional[float] = None,
    size: Union[None, int, tuple, str] = None,
) -> dict:
    """Simulates the capture a scene file describes (``ipsf simulate``).

    ``seed``, ``noise_sigma`` and ``size`` override the scene's, as the
    command's ``--seed``, ``--noise-sigma`` and ``--size`` do (``size``: N,
    ``(width, height)`` or ``"WxH"``). Returns a dict with ``observed``
    (float32, noise included), ``sharp`` (float32 ground truth aligned with
    the deblurred result), ``kernel`` (float64, the kernel to deblur with),
    ``mu_map`` (float64, speed ratio per pixel, maximum over the exposure)
    and ``meta`` (every parameter, as ``meta.json``). A capture with
    ``mu_max > 1`` gives a warning, as the command does.
    """
    # The command line refuses these as usage errors before reading the scene.
    if seed is not None and int(seed) < 0:
        raise ValueError(f"seed: must be >= 0, got {seed}")
    if noise_sigma is not None and not (np.isfinite(noise_sigma) and noise_sigma >= 0):
        raise ValueError(f"noise_sigma: must be a finite number >= 0, got {noise_sigma}")
    wh = _size_pair(size)
    observed, sharp, kern, mu_map, meta = _native.simulate(
        os.fspath(scene_path), None if seed is None else int(seed),
        None if noise_sigma is None else float(noise_sigma), wh)
    meta = json.loads(meta)
    mu_max = meta.get("mu_max")
    if mu_max is not None and mu_max > 1.0:
        warnings.warn(
            f"mu_max = {mu_max:.3f} > 1: parts of this capture cannot be deblurred well "
            "with one kernel",
            stacklevel=2,
        )
    return {"observed": observed, "sharp": sharp, "kernel": kern, "mu_map": mu_map, "meta": meta}


def _size_pair(size) -> Optional[tuple]:
    """``size`` as ``(width, height)``: N, (W, H) or "WxH"/"N" as ``--size``."""
    if size is None:
        return None
    if isinstance(size, str):
        parts = size.lower().split("x")
        try:
            vals = [int(p.strip()) for p in parts]
        except ValueError:
            raise ValueError(f"size: expected N or WxH with positive integers, got '{size}'") from None
        if len(vals) == 1:
            vals = vals * 2
    elif isinstance(size, (tuple, list)):
        vals = [int(v) for v in size]
    else:
        vals = [int(size)] * 2
    if len(vals) != 2 or min(vals) <= 0:
        raise ValueError(f"size: expected N or WxH with positive integers, got {size!r}")
    return (vals[0], vals[1])


def deblur(
    image: Any,
    kernel: Any,
    method: Optional[str] = None,
    nsr: Optional[float] = None,
    noise_sigma: Optional[float] = None,
    iterations: Optional[int] = None,
    boundary: Optional[str] = None,
) -> np.ndarray:
    """Deblurs ``image`` with ``kernel`` (``ipsf deblur``); the same numbers.

    ``method`` is ``"wiener"``, ``"hyper-laplacian"`` (default: sparse
    gradient prior with its weight set from the noise sigma), ``"tv"`` or
    ``"richardson-lucy"``; ``nsr`` alone selects Wiener with that constant
    noise-to-signal ratio; ``noise_sigma`` is the noise standard deviation on
    the linear [0, 1] scale (estimated from the image when neither is
    given); ``iterations`` is Richardson-Lucy's count (default 30);
    ``boundary`` is ``"reflect"`` (default) or ``"circular"``. A kernel that
    does not sum to 1 is normalised with a warning. The result has the
    input's shape and dtype, clipped to [0, 1].
    """
    img = _float_image(image, "image")
    k = _float_kernel(kernel)
    out, clipped, sigma, estimated, normalised = _native.deblur(
        img, k, method, None if nsr is None else float(nsr),
        None if noise_sigma is None else float(noise_sigma),
        None if iterations is None else int(iterations), boundary)
    if normalised is not None:
        warnings.warn(f"kernel sums to {normalised}; normalised to 1", stacklevel=2)
    return _like(out, np.asarray(image))
