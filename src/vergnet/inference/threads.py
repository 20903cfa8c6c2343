"""How many threads inference uses, set explicitly instead of "all cores".

PyTorch's intra-op pool defaults to one thread per core. On a small machine that is also doing
other work that oversubscribes the cores, and an OpenMP thread that loses its core stalls the
others at every barrier: one ``detect`` of the default checkpoint took 1,151 ms with 2 threads
beside two busy processes on 2 cores, against 30 ms with 1 thread. The rule here:

    threads = 1 on machines with <= 2 cores, else min(4, cores // 2)

(cores: the CPUs this process may run on). Half the cores leaves room for the camera driver,
the controller and the data path; beyond 4 threads the networks here gain little at batch 1.

``configure_threads(n)`` applies a count to torch (when asked, or when torch is already
imported) and to OpenCV, process-wide, and returns it; ``vergnet.inference`` and ``eval.py`` call
it, and the ONNX backend passes the same count to its session. Only the standard library is
imported at module level.
"""

from __future__ import annotations

import os
import sys


def available_cores() -> int:
    """CPUs this process may run on (its affinity mask), else ``os.cpu_count()``."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def default_threads(cores: int | None = None) -> int:
    """1 on machines with <= 2 cores, else min(4, cores // 2)."""
    cores = available_cores() if cores is None else int(cores)
    return 1 if cores <= 2 else min(4, cores // 2)


def resolve_threads(num_threads: int | None) -> int:
    """``None`` (or 0) -> ``default_threads()``; a positive integer as given; else ValueError."""
    if num_threads is None or (isinstance(num_threads, int) and num_threads == 0):
        return default_threads()
    if isinstance(num_threads, bool) or not isinstance(num_threads, int) or num_threads < 0:
        raise ValueError(
            f"num_threads must be a positive integer, or null / 0 for the default "
            f"({default_threads()} here: 1 on <= 2 cores, else min(4, cores // 2)); "
            f"got {num_threads!r}"
        )
    return num_threads


def configure_threads(
    num_threads: int | None = None, torch: bool | None = None, opencv: bool = True
) -> int:
    """Set the intra-op threads of torch and OpenCV to ``resolve_threads(num_threads)``.

    ``torch``: True imports torch and sets it; None (default) sets it only when torch is already
    imported (so the torch-free ONNX path never loads it); False leaves it. Process-wide: the
    last call wins. Returns the count.
    """
    n = resolve_threads(num_threads)
    if torch or (torch is None and sys.modules.get("torch") is not None):
        import torch as _torch

        if _torch.get_num_threads() != n:
            _torch.set_num_threads(n)
    if opencv:
        import cv2

        cv2.setNumThreads(n)
    return n
