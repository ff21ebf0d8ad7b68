"""Elementwise functions whose last bit does not depend on the CPU's SIMD level.

numpy picks its float64 loops for `tan`, `arccos`, `arctan`, `log`, `power` (and `exp`,
`arcsin`, `arctan2`, ...) by the SIMD level of the CPU it runs on, and X86_V4 (AVX-512) and
X86_V3 (AVX2) loops differ in the last bit (docs/kernel.md, "Bit-identity across processes
and machines"). The mesh stiffness tables were computed with them, so every kernel result
depended on the worker's CPU model: a chaotic cell ends elsewhere, a resume on another machine
is not bit-identical. These go through Python's `math` (the C library's functions, one
element at a time: ~0.1 us an element, ~0.1 s for a study's tables). numpy's `sin`, `cos`,
`sqrt`, `hypot` and arithmetic give the same bits at every level (measured) and stay numpy's.
tests/physics/test_portable.py runs the tables with numpy's SIMD loops switched off."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


def _nan_outside(f: Callable[[float], float]) -> Callable[[float], float]:
    def safe(x: float) -> float:  # numpy's answer (nan or -inf) where math raises
        try:
            return f(x)
        except ValueError:
            return -math.inf if x == 0.0 and f is math.log else math.nan
    return safe


def _elementwise(f: Callable[[float], float]) -> Callable[[float | np.ndarray], float | np.ndarray]:
    ufunc = np.frompyfunc(_nan_outside(f), 1, 1)

    def apply(x: float | np.ndarray) -> float | np.ndarray:
        a = np.asarray(x, dtype=float)
        if a.ndim == 0:
            return float(ufunc(float(a)))
        return ufunc(a).astype(float)

    apply.__name__ = apply.__qualname__ = f.__name__
    apply.__doc__ = f"math.{f.__name__} element by element (the same bits on every CPU)"
    return apply


tan = _elementwise(math.tan)
arccos = _elementwise(math.acos)
arctan = _elementwise(math.atan)
log = _elementwise(math.log)


_atan2 = np.frompyfunc(math.atan2, 2, 1)


def arctan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """math.atan2 element by element (the same bits on every CPU)."""
    return _atan2(np.asarray(y, dtype=float), np.asarray(x, dtype=float)).astype(float)


def cube(x: float | np.ndarray) -> float | np.ndarray:
    """x**3 as two products (numpy's `x**3` is its `power` loop, which differs by CPU)."""
    return x * x * x
