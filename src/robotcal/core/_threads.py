"""BLAS threads for the small dense problems of an identification and a pose design.

numpy's linear algebra runs in OpenBLAS (or MKL) threads. The matrices of a calibration are
tall and thin (3 N rows, tens of columns): splitting their SVDs and least-squares solves over
threads costs more than it saves, and on a loaded machine with few cores it can cost much more
(a 600 x 23 SVD took 78 ms on two threads against 0.5 ms on one while the other core was
busy). So :func:`blas_threads` runs them on one thread up to :data:`ONE_THREAD_ELEMENTS`
elements, and leaves the library's own setting above that, where threads start to pay
(``bench/threads_bench.py`` measures both).
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Iterator

from threadpoolctl import ThreadpoolController

ONE_THREAD_ELEMENTS = 2_000_000
"""Up to this many elements in the stacked Jacobian (equations times parameters) BLAS runs on one
thread: on the development machine one thread is 1.3-2.7x faster from 200 to 10^4 poses of a
7-joint arm (40 parameters), and two threads 15 % faster at 2 x 10^4."""


@contextlib.contextmanager
def blas_threads(elements: int) -> Iterator[None]:
    """One BLAS thread inside the block when the problem has at most :data:`ONE_THREAD_ELEMENTS` elements.

    Parameters
    ----------
    elements : int
        Size of the largest dense matrix the block factorises (rows times columns).
    """
    if elements > ONE_THREAD_ELEMENTS:
        yield
        return
    with _controller().limit(limits=1, user_api="blas"):
        yield


@functools.cache
def _controller() -> ThreadpoolController:
    """The loaded BLAS libraries, found once (a scan of the process's libraries costs about a millisecond)."""
    return ThreadpoolController()
