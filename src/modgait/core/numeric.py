"""Numeric kernels shared by the layers above, each with a fixed summation order (results are bit-reproducible)."""

from __future__ import annotations

import numpy as np

__all__ = ["dot3"]


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products over the last axis (length 3) of a and b (broadcast): (a0 b0 + a2 b2) + a1 b1.

    The order is the one numpy's einsum sums three products in on this machine (its SIMD reduction), which the
    objectives and connector loads were computed with; written out it is several times faster and gives the same
    values to the bit (except the sign of a zero: einsum's sum of -0.0 products is +0.0, this one's -0.0).
    """
    return np.asarray((a[..., 0] * b[..., 0] + a[..., 2] * b[..., 2]) + a[..., 1] * b[..., 1])
