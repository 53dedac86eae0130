"""Type stubs of the ipsf package (see the module docstring for conventions)."""

import os
from typing import Any, Literal, Optional, Tuple, Union, overload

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
@overload
def deblur(
    image: Union[ArrayLike, PathLike],
    kernel: Union[None, ArrayLike, PathLike] = None,
    *,
    radius: Optional[float] = None,
    mu: Optional[float] = None,
    angle: Optional[float] = None,
    focus_offset: Optional[float] = None,
    camera: Optional[PathLike] = None,
    depth_mm: Optional[float] = None,
    camera_crop: Union[None, str, Tuple[int, int, int, int]] = None,
    transfer: str = "linear",
    out_transfer: Optional[str] = None,
    saturation: Union[None, float, str] = None,
    method: Optional[str] = None,
    nsr: Optional[float] = None,
    noise_sigma: Optional[float] = None,
    iterations: Optional[int] = None,
    boundary: Optional[str] = None,
    noise_weights: bool = False,
    velocity_px_per_s: Optional[Tuple[float, float]] = None,
    exposure_s: Optional[float] = None,
    mu_map: Union[None, ArrayLike, PathLike] = None,
    angle_map: Union[None, ArrayLike, PathLike] = None,
    velocity_mm_per_s: Optional[Tuple[float, float, float]] = None,
    motion_aware: bool = False,
    return_report: Literal[False] = False,
    clip: bool = True,
    full_well: Optional[float] = None,
    read_noise: Optional[float] = None,
) -> np.ndarray: ...
@overload
def deblur(
    image: Union[ArrayLike, PathLike],
    kernel: Union[None, ArrayLike, PathLike] = None,
    *,
    radius: Optional[float] = None,
    mu: Optional[float] = None,
    angle: Optional[float] = None,
    focus_offset: Optional[float] = None,
    camera: Optional[PathLike] = None,
    depth_mm: Optional[float] = None,
    camera_crop: Union[None, str, Tuple[int, int, int, int]] = None,
    transfer: str = "linear",
    out_transfer: Optional[str] = None,
    saturation: Union[None, float, str] = None,
    method: Optional[str] = None,
    nsr: Optional[float] = None,
    noise_sigma: Optional[float] = None,
    iterations: Optional[int] = None,
    boundary: Optional[str] = None,
    noise_weights: bool = False,
    velocity_px_per_s: Optional[Tuple[float, float]] = None,
    exposure_s: Optional[float] = None,
    mu_map: Union[None, ArrayLike, PathLike] = None,
    angle_map: Union[None, ArrayLike, PathLike] = None,
    velocity_mm_per_s: Optional[Tuple[float, float, float]] = None,
    motion_aware: bool = False,
    return_report: Literal[True],
    clip: bool = True,
    full_well: Optional[float] = None,
    read_noise: Optional[float] = None,
) -> Tuple[np.ndarray, dict[str, Any]]: ...
def read_image(path: PathLike, transfer: str = "linear") -> npt.NDArray[np.float32]: ...
def write_image(path: PathLike, array: ArrayLike, transfer: str = "linear") -> None: ...
def target(
    size: Union[int, Tuple[int, int], str] = (1024, 768), seed: int = 1
) -> npt.NDArray[np.float32]: ...
def calibrate(
    shot: Union[ArrayLike, PathLike],
    target: Union[ArrayLike, PathLike],
    size: Optional[int] = None,
    transfer: str = "linear",
) -> Tuple[npt.NDArray[np.float64], dict[str, Any]]: ...
def fit_noise(image: Union[ArrayLike, PathLike]) -> dict[str, list[Any]]: ...
