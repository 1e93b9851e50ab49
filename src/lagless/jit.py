"""Compiled per-tick kernels: numba's ``njit`` over plain-float Python functions.

The space trial's 1 kHz tick is a chain of small numeric steps (the virtual robot's
dynamics, the fixtures, the device, the remote servo, the pod's wrench), each a few
microseconds of interpreted float arithmetic. :func:`kernel` compiles such a function
with numba (cached on disk beside its module, so a process after the first loads it
instead of compiling it) and keeps the plain function as ``.py_func``: the tests check
every compiled kernel against its interpreted self.

Setting the environment variable ``LAGLESS_JIT=0`` runs every kernel interpreted (slower,
same results up to rounding): for debugging, or where numba cannot compile.

A kernel takes and returns floats, ints, bools, tuples of them and float64 arrays only.
Compiled, it raises nothing: where plain Python raises (``math.cos(inf)``, an overflowing
power), it yields an inf or a NaN. So callers check a result's finiteness, and catch
ValueError and OverflowError only for the interpreted case.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt

__all__ = ["ENABLED", "array3", "kernel"]

F = TypeVar("F", bound=Callable[..., Any])

ENABLED = os.environ.get("LAGLESS_JIT", "1").strip() != "0"
"""Whether kernels are compiled (``LAGLESS_JIT`` unset, or anything but ``0``)."""


def kernel(fn: F) -> F:
    """``fn`` compiled in numba's no-Python mode (cached), or ``fn`` itself with ``LAGLESS_JIT=0``.

    Either way the plain function stays reachable as ``.py_func`` (the interpreted oracle).
    Simplification: no ``fastmath``, so a kernel rounds as the interpreter does, operation by
    operation (libm may still differ in the last bit of a cosine).
    """
    if not ENABLED:
        fn.py_func = fn  # type: ignore[attr-defined]
        return fn
    import numba  # imported here: ~0.5 s, paid only by a process that compiles kernels

    return cast(F, numba.njit(cache=True, nogil=True)(fn))


def array3(v: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``v`` as the float array (3,) a kernel takes: ``v`` itself in the common case (fast)."""
    if type(v) is np.ndarray and v.dtype == np.float64 and v.shape == (3,):
        return v
    out: npt.NDArray[np.float64] = np.array(v, dtype=float).reshape(3)
    return out
