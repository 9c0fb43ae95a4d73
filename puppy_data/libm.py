"""The C library's math functions over arrays, element by element: values that do not depend on numpy's vector loops.

numpy computes ``sin``, ``cos``, ``exp``, ``log`` and a few others over float64
arrays with its own AVX-512 loops on a CPU that has AVX-512, and with the C
library's functions on one that has not; the two differ in the last bit for
some arguments (numpy issue 23523). In a simulation such a bit grows into
another trajectory, and one seed gives other samples on another machine. The
code that decides samples (the hip targets, the bumps of a ground, the ground
recogniser's belief) takes these functions from here: what it computes then
depends on the C library, as MuJoCo's own sines and cosines do, and not on the
width of the CPU's vectors. On a CPU without AVX-512 the values are numpy's.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np


def _elementwise(function: Callable[[float], float], x) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    return np.fromiter(map(function, a.ravel().tolist()), np.float64, a.size).reshape(a.shape)


def sin(x) -> np.ndarray:
    """``math.sin`` of every element of ``x`` (rad), as a float64 array of its shape."""
    return _elementwise(math.sin, x)


def exp(x) -> np.ndarray:
    """``math.exp`` of every element of ``x``, as a float64 array of its shape."""
    return _elementwise(math.exp, x)


def log(x) -> np.ndarray:
    """``math.log`` of every element of ``x`` (each > 0), as a float64 array of its shape."""
    return _elementwise(math.log, x)
