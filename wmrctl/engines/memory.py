"""The engines' allocator setting: NumPy's short-lived temporaries kept on the heap (glibc).

A leaf of the engines: the batch engine calls it in the caller's process when asked, and the
execution layer (:mod:`wmrctl.engines.execution`) in every worker process at its first task.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import platform

_HEAP_TUNED = False


def prefer_heap_memory():
    """Keep NumPy's per-step temporaries on the heap instead of fresh ``mmap`` pages (glibc).

    A batch step allocates and frees dozens of arrays of ~100-200 kB. glibc serves blocks above
    its mmap threshold (128 kB, adapting upward) with fresh pages and returns them on free, so
    every step pays page faults, which are expensive in a virtual machine: measured here, a
    ``B*B + C*C`` on (9, 3, 1000) arrays took ~450 µs instead of ~45 µs. Raising the mmap and
    trim thresholds (to 32 and 128 MiB) lets freed blocks be reused (memory is reused, not
    leaked); a no-op off glibc.

    It is a global setting of the process that calls it: the batch engine calls it in its
    worker processes only, and in the caller's process only when asked
    (``run_batches(..., execution=Execution(tune_memory=True))``). Once per process.
    """
    global _HEAP_TUNED
    if _HEAP_TUNED:
        return
    _HEAP_TUNED = True
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        m_trim_threshold, m_mmap_threshold = -1, -3
        libc.mallopt(m_mmap_threshold, 32 * 1024 * 1024)
        libc.mallopt(m_trim_threshold, 128 * 1024 * 1024)
