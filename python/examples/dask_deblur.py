"""Deblur a stack of frames (a folder of images, a video's frames as one
``.npy`` of shape (N, H, W) or (N, H, W, 3)) with ipsf on a Dask cluster:
one task per frame, the kernel sent to every worker once.

    python dask_deblur.py FRAMES --kernel K.npy --out OUT_DIR [--workers 2]
    python dask_deblur.py FRAMES --kernel K.npy --out OUT_DIR --scheduler tcp://HOST:8786

Without ``--scheduler`` a LocalCluster with ``--workers`` worker processes is
started here; with it, the same code runs on an existing cluster (start one
with ``dask scheduler`` on one machine and ``dask worker tcp://HOST:8786
--nthreads 1`` on each of the others; every worker needs ``pip install
./python`` of this repository and must see FRAMES and OUT_DIR, e.g. on a
shared file system). Each worker runs ipsf with ``--threads`` threads (by
default the worker's own thread count), so processes do not oversubscribe
their cores.

Frames are written as ``OUT_DIR/<name>.npy`` (float32), each atomically (a
temporary name, then a rename), so an interrupted run leaves no partial
frame. The run prints the frames per second it achieved.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

import ipsf


def list_frames(src: Path):
    """Frame sources: ``(name, loader)`` pairs, in order."""
    if src.is_dir():
        files = sorted(p for p in src.iterdir() if p.suffix.lower() == ".npy")
        if not files:
            raise SystemExit(f"dask_deblur: error: {src} holds no .npy frames")
        return [(p.stem, str(p), None) for p in files]
    stack = np.load(src, mmap_mode="r")
    if stack.ndim not in (3, 4):
        raise SystemExit(
            f"dask_deblur: error: {src}: a stack must be (N, H, W) or (N, H, W, 3), got {stack.shape}"
        )
    return [(f"frame_{i:05d}", str(src), i) for i in range(stack.shape[0])]


def load(path: str, index):
    if index is None:
        return np.load(path)
    return np.array(np.load(path, mmap_mode="r")[index])


def deblur_frame(name: str, path: str, index, kernel: np.ndarray, out_dir: str,
                 threads: int, nsr, noise_sigma, method) -> str:
    """One task: read a frame, deblur it, write it; returns the output path."""
    ipsf.set_num_threads(threads)
    frame = load(path, index)
    result = ipsf.deblur(frame, kernel, method=method, nsr=nsr, noise_sigma=noise_sigma)
    out = Path(out_dir) / f"{name}.npy"
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        np.save(f, result.astype(np.float32))
    os.replace(tmp, out)
    return str(out)


def run(frames: Path, kernel_path: Path, out_dir: Path, workers: int, scheduler, threads,
        nsr, noise_sigma, method) -> float:
    """Deblurs every frame; returns the throughput in frames per second."""
    from dask.distributed import Client, LocalCluster

    out_dir.mkdir(parents=True, exist_ok=True)
    kernel = np.load(kernel_path)
    sources = list_frames(frames)
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        per_worker = threads or 1
        # The kernel travels to every worker once; tasks refer to it.
        kernel_future = client.scatter(kernel, broadcast=True)
        t0 = time.perf_counter()
        futures = [
            client.submit(deblur_frame, name, path, index, kernel_future, str(out_dir),
                          per_worker, nsr, noise_sigma, method, key=f"deblur-{name}")
            for name, path, index in sources
        ]
        client.gather(futures)
        elapsed = time.perf_counter() - t0
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return len(sources) / elapsed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("frames", type=Path, help="a folder of .npy frames or one (N, H, W[, 3]) .npy stack")
    ap.add_argument("--kernel", type=Path, required=True, help="kernel .npy (odd N x N, sums to 1)")
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes (no --scheduler)")
    ap.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    ap.add_argument("--threads", type=int, default=1, help="ipsf threads per worker (default 1)")
    ap.add_argument("--method", default=None, help="as ipsf deblur --method")
    ap.add_argument("--nsr", type=float, default=None, help="as ipsf deblur --nsr")
    ap.add_argument("--noise-sigma", type=float, default=None, help="as ipsf deblur --noise-sigma")
    a = ap.parse_args(argv)
    fps = run(a.frames, a.kernel, a.out, a.workers, a.scheduler, a.threads, a.nsr,
              a.noise_sigma, a.method)
    where = a.scheduler or f"LocalCluster with {a.workers} worker(s)"
    print(f"deblurred {len(list_frames(a.frames))} frames on {where}: {fps:.2f} frames/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
