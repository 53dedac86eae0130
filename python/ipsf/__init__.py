"""Focus-sweep imaging with the integrated PSF (IPSF), from Python.

The functions here are the ``ipsf`` command line's, on NumPy arrays, with
the same conventions (see the project's docs/CONVENTIONS.md):

- images are ``(H, W)`` or ``(H, W, 3)`` arrays of linear intensities in
  [0, 1], float32 or float64; results keep the shape, and a float64 input
  gives a float64 result (the computation runs in float32, as the command
  line's does, so both give the same numbers);
- a kernel is an odd ``N x N`` float64 array summing to 1 whose centre
  element is the point's position at its focus time, each element the
  integral over its pixel's square;
- angles are degrees counter-clockwise on screen (90 points up); radii and
  speeds are sensor pixels.

Photographs go through the same pipeline as ``ipsf deblur``: :func:`deblur`
takes an array of *stored* values (decoded to linear light with
``transfer``) or a file path, and a kernel array, a blur radius or a camera
file; :func:`read_image` and :func:`write_image` read and write files as the
command line does; :func:`target` and :func:`calibrate` are ``ipsf target``
and ``ipsf calibrate``; :func:`fit_noise` is the pipeline's Poisson-Gaussian
noise fit.

Errors raise ``ValueError`` (bad values), ``TypeError`` (an argument of the
wrong type) or ``OSError`` (files: ``FileNotFoundError``, ``IsADirectoryError``
for a folder given as a file) with the command line's one-line message;
arrays are checked from their shape, against the pixel limit, before they
are copied. Long calls release the GIL; :func:`set_num_threads` sets how many
threads ipsf itself uses.
"""

from __future__ import annotations

import json
import numbers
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
    "read_image",
    "write_image",
    "target",
    "calibrate",
    "fit_noise",
    "set_num_threads",
    "get_num_threads",
]

PathLike = Union[str, "os.PathLike[str]"]


_LIMITS: Optional[tuple] = None

#: The most threads :func:`set_num_threads` starts.
_MAX_THREADS = 1024

#: The largest side, seed or count passed to the native side as an unsigned
#: 64-bit number (larger ones are refused by name, not as OverflowError).
_MAX_U63 = 2**63 - 1


def _limits() -> tuple:
    """``(max_pixels, max_kernel_side)``, the limits the native calls apply."""
    global _LIMITS
    if _LIMITS is None:
        _LIMITS = tuple(_native.limits())
    return _LIMITS


def _is_path(a: Any) -> bool:
    return isinstance(a, (str, os.PathLike))


def _array(a: Any, name: str, expected: str = "a NumPy array") -> np.ndarray:
    """``a`` as an ndarray without copying it (a list or an object with
    ``__array__`` is converted); TypeError for what is not an array of
    numbers, ValueError for a dtype other than float32/float64."""
    if isinstance(a, np.ndarray):
        arr = a
    elif isinstance(a, (list, tuple)) or hasattr(a, "__array__") or hasattr(a, "__array_interface__"):
        arr = np.asarray(a)
    else:
        raise TypeError(f"{name}: expected {expected}, got {type(a).__name__}")
    if arr.dtype.kind not in "fiucb":
        raise TypeError(f"{name}: expected an array of numbers, got dtype {arr.dtype}")
    if not (arr.dtype.kind == "f" and arr.dtype.itemsize in (4, 8)):
        raise ValueError(f"{name}: must be a float32 or float64 array, got {arr.dtype}")
    return arr


def _check_image_shape(arr: np.ndarray, name: str) -> None:
    """The image rules on the shape alone: (H, W), (H, W, 1) or (H, W, 3),
    not empty, at most the pixel limit (checked before anything is copied,
    so a broadcast view of any size costs nothing to refuse)."""
    if arr.ndim not in (2, 3):
        raise ValueError(
            f"{name}: must be a 2-D (H, W) or 3-D (H, W, C) array, got {arr.ndim} dimensions"
        )
    if 0 in arr.shape:
        raise ValueError(f"{name}: is empty (shape {arr.shape})")
    h, w = arr.shape[0], arr.shape[1]
    limit = _limits()[0]
    if h * w > limit:
        raise ValueError(f"{name}: {w} x {h} = {h * w} pixels exceeds the limit of {limit}")
    if arr.ndim == 3 and arr.shape[2] not in (1, 3):
        raise ValueError(
            f"{name}: must have 1 or 3 channels (grey or RGB), got {arr.shape[2]} (shape {arr.shape})"
        )


def _image_array(a: Any, name: str, expected: str = "a NumPy array") -> np.ndarray:
    """An image array checked and passed on as an aligned float32 or float64
    array in native byte order, without a copy when it already is one (the
    native side converts while it copies, whatever the strides or order)."""
    arr = _array(a, name, expected)
    _check_image_shape(arr, name)
    if not arr.dtype.isnative or not arr.flags.aligned:
        arr = arr.astype(np.float32 if arr.dtype.itemsize == 4 else np.float64)
    return arr


def _image_or_path(a: Any, name: str) -> Any:
    """A path (as ``str``) or a checked image array."""
    if _is_path(a):
        return os.fspath(a)
    return _image_array(a, name, "a NumPy array or a path")


def _float_image(a: Any, name: str) -> np.ndarray:
    """``a`` as a C-ordered float32 array, its shape checked first."""
    return np.ascontiguousarray(_image_array(a, name), dtype=np.float32)


def _float_kernel(k: Any) -> np.ndarray:
    """A kernel array checked from its shape (2-D, not empty, at most the
    kernel side limit), then copied as C-ordered float64."""
    arr = _array(k, "kernel")
    if arr.ndim != 2:
        raise ValueError(f"kernel: must be a 2-D array, got {arr.ndim} dimensions")
    if 0 in arr.shape:
        raise ValueError(f"kernel: is empty (shape {arr.shape})")
    side = _limits()[1]
    if max(arr.shape) > side:
        raise ValueError(
            f"kernel: {arr.shape[0]} x {arr.shape[1]} exceeds the kernel side limit {side}"
        )
    return np.ascontiguousarray(arr, dtype=np.float64)


def _numbers(name: str, v: Any, n: int) -> Optional[tuple]:
    """``n`` real numbers (a tuple, list or 1-D array), as floats."""
    if v is None:
        return None
    if isinstance(v, (str, bytes)) or not hasattr(v, "__len__"):
        raise TypeError(f"{name}: expected {n} numbers, got {type(v).__name__}")
    if len(v) != n:
        raise ValueError(f"{name}: expected {n} numbers, got {len(v)}")
    return tuple(_real(name, x) for x in v)


def _motion_map(name: str, v: Any) -> Any:
    """A motion map: a path (as ``str``) or a 2-D array, its shape checked
    against the pixel limit before it is copied as C-ordered float64."""
    if v is None:
        return None
    if _is_path(v):
        return os.fspath(v)
    arr = _array(v, name)
    if arr.ndim != 2:
        raise ValueError(f"{name}: must be a 2-D (height x width) array, got {arr.ndim} dimensions")
    if 0 in arr.shape:
        raise ValueError(f"{name}: is empty (shape {arr.shape})")
    if arr.shape[0] * arr.shape[1] > _limits()[0]:
        raise ValueError(
            f"{name}: {arr.shape[1]} x {arr.shape[0]} exceeds the pixel limit {_limits()[0]}"
        )
    return np.ascontiguousarray(arr, dtype=np.float64)


def _real(name: str, v: Any) -> Optional[float]:
    if v is None:
        return None
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        raise TypeError(f"{name}: expected a number, got {type(v).__name__}")
    return float(v)


def _integer(name: str, v: Any) -> Optional[int]:
    if v is None:
        return None
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
        raise TypeError(f"{name}: expected an integer, got {type(v).__name__}")
    v = int(v)
    if not -(2**63) <= v < 2**63:
        raise ValueError(f"{name}: {v} is out of range")
    return v


def _required_real(name: str, v: Any) -> float:
    if v is None:
        raise TypeError(f"{name}: expected a number, got None")
    return _real(name, v)


def _count(name: str, v: Any, limit: int) -> int:
    """A whole number in [0, limit], for sizes and counts the native side
    takes as unsigned (so a too large one is a ValueError, not an
    OverflowError)."""
    v = _integer(name, v)
    if v is None:
        raise TypeError(f"{name}: expected an integer, got None")
    if v < 0:
        raise ValueError(f"{name}: must be >= 0, got {v}")
    if v > limit:
        raise ValueError(f"{name}: {v} exceeds the limit of {limit}")
    return v


def _text(name: str, v: Any) -> Optional[str]:
    if v is None:
        return None
    if not isinstance(v, str):
        raise TypeError(f"{name}: expected a string, got {type(v).__name__}")
    return v


def _path(name: str, v: Any) -> Optional[str]:
    if v is None:
        return None
    if not _is_path(v):
        raise TypeError(f"{name}: expected a path (str or os.PathLike), got {type(v).__name__}")
    return os.fspath(v)


def _saturation(v: Any) -> Optional[str]:
    """``saturation`` as ``--saturation`` spells it: a level or ``"none"``."""
    if v is None or isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        raise TypeError(f"saturation: expected a level in (0, 1] or 'none', got {type(v).__name__}")
    return repr(float(v))


def _crop(v: Any) -> Optional[str]:
    """``camera_crop`` as ``--camera-crop`` spells it: ``"X,Y,W,H"``."""
    if v is None or isinstance(v, str):
        return v
    if not isinstance(v, (tuple, list)):
        raise TypeError(
            f"camera_crop: expected (x, y, w, h) or 'X,Y,W,H', got {type(v).__name__}"
        )
    if len(v) != 4:
        raise ValueError(f"camera_crop: expected four values (x, y, w, h), got {len(v)}")
    return ",".join(str(_integer("camera_crop", x)) for x in v)


def _warn_lines(lines, stacklevel: int = 3) -> None:
    """Report lines that are warnings, as Python warnings."""
    for line in lines:
        if line.startswith("warning:"):
            warnings.warn(line[len("warning:"):].strip(), stacklevel=stacklevel)


def set_num_threads(n: int) -> None:
    """Use ``n`` threads for ipsf's own work (0: one per core).

    A process-per-core engine (Dask's process or distributed workers with
    one thread each, Ray) should set 1, so the machine is not oversubscribed.
    """
    _native.set_num_threads(_count("n", n, _MAX_THREADS))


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
    radius = _required_real("radius", radius)
    mu = _required_real("mu", mu)
    angle = _required_real("angle", angle)
    focus_offset = _required_real("focus_offset", focus_offset)
    size = _integer("size", size)
    method = _text("method", method)
    if mu > 1.0:
        warnings.warn(
            f"mu = {mu} > 1: the blur centre leaves the blur disc; a capture with this "
            "motion cannot be deblurred well with the static kernel",
            stacklevel=2,
        )
    return _native.kernel(radius, mu, angle, focus_offset, size,
                          "analytic" if method is None else method)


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
    return _native.levin_kernel(_required_real("max_speed", max_speed),
                                _required_real("object_speed", object_speed),
                                _required_real("radius_static", radius_static),
                                _integer("size", size))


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
    return json.loads(_native.design_json(_path("camera_path", camera_path),
                                          _real("max_speed_px_per_s", max_speed_px_per_s),
                                          _real("depth_mm", depth_mm)))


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
    ``mu_map`` (float64, speed ratio per pixel, maximum over the exposure),
    ``angle_map`` (float64, the motion direction per pixel in degrees
    counter-clockwise on screen, as ``angle_map.npy``) and ``meta`` (every parameter, as ``meta.json``). A capture with
    ``mu_max > 1`` gives a warning, as the command does.
    """
    # The command line refuses these as usage errors before reading the scene.
    scene_path = _path("scene_path", scene_path)
    if scene_path is None:
        raise TypeError("scene_path: expected a path (str or os.PathLike), got None")
    seed = None if seed is None else _count("seed", seed, _MAX_U63)
    noise_sigma = _real("noise_sigma", noise_sigma)
    if noise_sigma is not None and not (np.isfinite(noise_sigma) and noise_sigma >= 0):
        raise ValueError(f"noise_sigma: must be a finite number >= 0, got {noise_sigma}")
    wh = _size_pair(size)
    observed, sharp, kern, mu_map, angle_map, meta = _native.simulate(
        scene_path, seed, noise_sigma, wh
    )
    meta = json.loads(meta)
    mu_max = meta.get("mu_max")
    if mu_max is not None and mu_max > 1.0:
        warnings.warn(
            f"mu_max = {mu_max:.3f} > 1: parts of this capture cannot be deblurred well "
            "with one kernel",
            stacklevel=2,
        )
    return {
        "observed": observed,
        "sharp": sharp,
        "kernel": kern,
        "mu_map": mu_map,
        "angle_map": angle_map,
        "meta": meta,
    }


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
        vals = [_integer("size", v) for v in size]
        if None in vals:
            raise TypeError(f"size: expected integers, got {size!r}")
    else:
        vals = [_integer("size", size)] * 2
    if len(vals) != 2 or min(vals) <= 0:
        raise ValueError(f"size: expected N or WxH with positive integers, got {size!r}")
    if max(vals) > _MAX_U63:
        raise ValueError(f"size: {max(vals)} px is out of range")
    return (vals[0], vals[1])


def deblur(
    image: Any,
    kernel: Any = None,
    *,
    radius: Optional[float] = None,
    mu: Optional[float] = None,
    angle: Optional[float] = None,
    focus_offset: Optional[float] = None,
    camera: Optional[PathLike] = None,
    depth_mm: Optional[float] = None,
    camera_crop: Union[None, str, tuple] = None,
    transfer: str = "linear",
    out_transfer: Optional[str] = None,
    saturation: Union[None, float, str] = None,
    method: Optional[str] = None,
    nsr: Optional[float] = None,
    noise_sigma: Optional[float] = None,
    iterations: Optional[int] = None,
    boundary: Optional[str] = None,
    noise_weights: bool = False,
    velocity_px_per_s: Optional[tuple] = None,
    exposure_s: Optional[float] = None,
    mu_map: Any = None,
    angle_map: Any = None,
    velocity_mm_per_s: Optional[tuple] = None,
    motion_aware: bool = False,
    return_report: bool = False,
    clip: bool = True,
    full_well: Optional[float] = None,
    read_noise: Optional[float] = None,
):
    """Deblurs a photograph (``ipsf deblur``): the same pipeline, the same numbers.

    ``image`` is an ``(H, W)`` or ``(H, W, C)`` float32/float64 array of
    *stored* values on the file's [0, 1] scale, or the path of an image file
    (PNG, TIFF, JPEG, DNG, ``.npy``), read exactly as the command line reads
    it. Stored values at or above ``saturation`` (default 1; ``"none"``
    turns it off) are saturated: the default method leaves them out of the
    data. The values are decoded to linear light with ``transfer``
    (``"linear"``, ``"srgb"``, ``"gamma:G"``), deblurred, clipped to [0, 1]
    and encoded with ``out_transfer`` (default: ``transfer``).

    The kernel comes from exactly one of:

    - ``kernel``: an odd N x N array (or the path of a ``.npy`` kernel, as
      ``--kernel``); one that does not sum to 1 is normalised, with a
      warning;
    - ``radius``: the closed-form IPSF of blur radius R = s_b T / 2 px,
      with ``mu``, ``angle`` (degrees) and ``focus_offset`` as in
      :func:`kernel`;
    - ``camera``: a camera TOML file, at ``depth_mm`` (default: its focus
      distance), for an image that is the whole sensor or ``camera_crop``
      of it (``(x, y, w, h)`` or ``"X,Y,W,H"``, sensor px): one kernel for
      a telecentric lens, a kernel field over the frame for a perspective
      lens.

    ``method`` is ``"wiener"``, ``"hyper-laplacian"`` (default: sparse
    gradient prior with its weight set from the noise sigma), ``"tv"``,
    ``"richardson-lucy"`` or ``"bm3d"`` (regularised inversion and BM3D
    collaborative filtering of its coloured noise: the best quality, 5 times
    the time of the default at 256 x 256, 14 times at 1024 x 1024; one
    kernel, not a kernel field); ``nsr`` alone selects Wiener with that constant
    noise-to-signal ratio; ``noise_sigma`` is the noise standard deviation on
    the linear [0, 1] scale (fitted per channel, Poisson-Gaussian, when
    neither is given; a Bayer DNG's at its photosites); ``full_well``
    (electrons) with ``read_noise`` (raw [0, 1] scale, before white balance)
    give the sensor's noise instead of fitting it (``--full-well``,
    ``--read-noise``); ``iterations`` is Richardson-Lucy's count (default
    30); ``boundary`` is ``"unknown"`` (the scene goes on beyond the frame:
    those pixels are unknowns of the solve; the default, except for Wiener,
    whose closed form runs on ``"reflect"``), ``"reflect"`` (mirror and fade,
    taken as data) or ``"periodic"``. ``clip=False`` (``--no-clip``) keeps
    values outside [0, 1] in the returned array.
    ``noise_weights=True`` (with the noise fitted, sparse-prior methods)
    weights each pixel's data by its own fitted noise level instead of one
    RMS sigma per channel (``--noise-weights``: +0.1 to 0.2 dB on shot
    noise, five conjugate-gradient steps per iteration, several times
    slower).

    A known image motion replaces the static kernel by the moving-point IPSF
    of each region's motion (``radius`` or ``camera`` give the blur radius
    and focus offset; at most one of): ``velocity_px_per_s=(vx, vy)`` in
    sensor px/s, x right, y down (``mu = |v| / s_b`` with ``s_b = 2 R / T``,
    ``T = exposure_s``, default 1, or the camera's); ``mu_map`` and
    ``angle_map``, ``(H, W)`` arrays or ``.npy`` paths of the speed ratio and
    direction per pixel (as :func:`simulate` returns them);
    ``velocity_mm_per_s=(vx, vy, vz)``, an object velocity through the
    camera model (with ``camera``). As ``--velocity-px-per-s``,
    ``--mu-map``/``--angle-map`` and ``--velocity-mm-per-s``.
    ``motion_aware=True`` (estimating the motion from the capture itself)
    is not available yet and raises ``ValueError``.

    Returns an array of the input's shape (float64 for a float64 array,
    else float32); with ``return_report=True``, ``(array, report)`` where
    ``report`` is the dict ``ipsf deblur --json`` prints (method, kernel,
    noise per channel, saturated pixels, clipping). The report's warnings
    are raised as Python warnings.
    """
    img = _image_or_path(image, "image")
    k_arr = k_path = None
    if kernel is not None:
        if _is_path(kernel):
            k_path = os.fspath(kernel)
        else:
            k_arr = _float_kernel(kernel)
    for name, flag in (("return_report", return_report), ("noise_weights", noise_weights),
                       ("motion_aware", motion_aware), ("clip", clip)):
        if not isinstance(flag, (bool, np.bool_)):
            raise TypeError(f"{name}: expected a bool, got {type(flag).__name__}")
    if motion_aware:
        raise ValueError(
            "motion_aware: estimating the motion from the capture is not available; give the "
            "motion (velocity_px_per_s, mu_map and angle_map, or velocity_mm_per_s)"
        )
    out, report, lines = _native.deblur(
        img, k_arr, k_path,
        _real("radius", radius), _real("mu", mu), _real("angle", angle),
        _real("focus_offset", focus_offset), _path("camera", camera),
        _real("depth_mm", depth_mm), _crop(camera_crop),
        _text("transfer", transfer), _text("out_transfer", out_transfer),
        _saturation(saturation), _text("method", method), _real("nsr", nsr),
        _real("noise_sigma", noise_sigma), _integer("iterations", iterations),
        _text("boundary", boundary), bool(noise_weights),
        _numbers("velocity_px_per_s", velocity_px_per_s, 2), _real("exposure_s", exposure_s),
        _motion_map("mu_map", mu_map), _motion_map("angle_map", angle_map),
        _numbers("velocity_mm_per_s", velocity_mm_per_s, 3), bool(clip),
        _real("full_well", full_well), _real("read_noise", read_noise))
    _warn_lines(lines)
    if isinstance(img, np.ndarray) and img.dtype.itemsize == 8:
        out = out.astype(np.float64)
    if return_report:
        return out, json.loads(report)
    return out


def read_image(path: PathLike, transfer: str = "linear") -> np.ndarray:
    """Reads an image file as ``ipsf deblur`` reads its input: PNG (8/16-bit),
    TIFF (8/16-bit, float), JPEG, DNG (linear camera RGB, demosaiced) or
    ``.npy``; stored values on the [0, 1] scale decoded to linear light with
    ``transfer`` (``"linear"``: the stored values). Returns float32, ``(H, W)``
    or ``(H, W, 3)``."""
    return _native.read_image_file(_path("path", path), _text("transfer", transfer))


def write_image(path: PathLike, array: Any, transfer: str = "linear") -> None:
    """Writes linear values as the command line writes its outputs: encoded
    with ``transfer``, then ``.png`` 16-bit, ``.tif``/``.tiff`` 16-bit
    (clipped to [0, 1] and rounded; a warning says how many values were
    clipped) or ``.npy`` float32, atomically (a temporary file, then a
    rename)."""
    p = _path("path", path)
    arr = _image_array(array, "array")
    note = _native.write_image_file(p, arr, _text("transfer", transfer))
    if note is not None:
        warnings.warn(note, stacklevel=2)


def target(size: Union[int, tuple, str] = (1024, 768), seed: int = 1) -> np.ndarray:
    """The calibration target ``ipsf target --size WxH --seed N`` writes, as
    a float32 array of its cells (0 black, 1 white; ``(H, W)``). ``size`` is
    ``(width, height)`` in cells, N or ``"WxH"`` (72 to 16384 a side)."""
    if size is None:
        raise TypeError("size: expected N, (width, height) or 'WxH', got None")
    w, h = _size_pair(size)
    return _native.target(w, h, _count("seed", seed, _MAX_U63))


def calibrate(shot: Any, target: Any, size: Optional[int] = None,
              transfer: str = "linear") -> tuple:
    """Measures the camera's kernel from a shot of a target (``ipsf calibrate``).

    ``shot`` is an array of stored values (colour is averaged to one plane)
    or an image path; ``target`` the target's cells (:func:`target`) or the
    path of the PNG ``ipsf target`` wrote. ``size`` is the odd kernel side
    (default 41); ``transfer`` decodes the shot to linear values. Returns
    ``(kernel, report)``: the float64 kernel (non-negative, sums to 1) and
    the dict ``ipsf calibrate --json`` prints (best-fitting model IPSF, L1
    distance from it, mass outside it, fit residual, coverage, ...). A shot
    without the target, a target of another seed, or the two swapped raise
    ValueError.
    """
    s = _image_or_path(shot, "shot")
    t = _image_or_path(target, "target")
    kern, report, warning = _native.calibrate(s, t, _integer("size", size),
                                              _text("transfer", transfer))
    if warning is not None:
        warnings.warn(warning, stacklevel=2)
    return kern, json.loads(report)


def fit_noise(image: Any) -> dict:
    """Fits the Poisson-Gaussian noise model var(y) = a y + b (Foi et al. 2008)
    to each channel of an image of linear values (an array or a path),
    exactly as :func:`deblur` fits it when the noise is not given (values at
    or above 1 are saturated and left out). A Bayer DNG given by its path is
    fitted at its photosites: ``full_well_e`` and ``read_noise`` are then its
    channel's photosites' (the sensor's full well over the white-balance
    gain, its read noise times the gain), while ``a``, ``b``, ``rms_sigma``
    and ``sigma_range`` are the demosaiced channel's curve.

    Returns a dict of lists, one entry per channel: ``a`` (1 / full well),
    ``b`` (read noise squared), ``full_well_e`` (electrons; ``inf`` without
    shot noise), ``read_noise`` (sqrt b), ``rms_sigma`` (the model's RMS
    sigma over the channel, what sets the deblurring's regularisation),
    ``sigma_range`` (the sigma at the darkest and brightest 1 % of the
    channel) and ``sigma`` (the sigma the pipeline uses: ``rms_sigma``, or
    for an image too small or too textured to fit, where the model's fields
    are None, a Gaussian estimate).
    """
    fits = _native.fit_noise(_image_or_path(image, "image"))
    keys = ("a", "b", "full_well_e", "read_noise", "rms_sigma", "sigma", "sigma_range")
    return {k: [f[i] for f in fits] for i, k in enumerate(keys)}
