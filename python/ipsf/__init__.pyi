"""Type stubs of the ipsf package (see the module docstring for conventions)."""

import os
from typing import Any, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, os.PathLike[str]]
ArrayLike = npt.ArrayLike

def set_num_threads(n: int) -> None: ...
def get_num_threads() -> int: ...
def kernel(
    radius: float,
    mu: float = 0.0,
    angle: float = 0.0,
    focus_offset: float = 0.0,
    size: Optional[int] = None,
    method: str = "analytic",
) -> npt.NDArray[np.float64]: ...
def levin_kernel(
    max_speed: float,
    object_speed: float = 0.0,
    radius_static: float = 0.0,
    size: Optional[int] = None,
) -> npt.NDArray[np.float64]: ...
def psnr(reference: ArrayLike, test: ArrayLike) -> float: ...
def ssim(reference: ArrayLike, test: ArrayLike) -> float: ...
def design(
    camera_path: PathLike,
    max_speed_px_per_s: Optional[float] = None,
    depth_mm: Optional[float] = None,
) -> dict[str, Any]: ...
def simulate(
    scene_path: PathLike,
    seed: Optional[int] = None,
    noise_sigma: Optional[float] = None,
    size: Union[None, int, Tuple[int, int], str] = None,
) -> dict[str, Any]: ...
def deblur(
    image: ArrayLike,
    kernel: ArrayLike,
    method: Optional[str] = None,
    nsr: Optional[float] = None,
    noise_sigma: Optional[float] = None,
    iterations: Optional[int] = None,
    boundary: Optional[str] = None,
) -> np.ndarray: ...
