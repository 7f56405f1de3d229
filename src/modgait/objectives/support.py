"""Support polygon geometry: signed CoM distance to the hull of the feet in contact, vectorised over time."""

from __future__ import annotations

from itertools import combinations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

_EPS = 1e-9


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _segment_distance(p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    ab = b - a
    denom = np.maximum((ab * ab).sum(-1), _EPS)
    s = np.clip(((p - a) * ab).sum(-1) / denom, 0.0, 1.0)
    return np.asarray(np.linalg.norm(p - (a + s[..., None] * ab), axis=-1))


def signed_distance(point: NDArray[np.float64], feet: NDArray[np.float64],
                    contact: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Signed distance (T,) of 2-D points (T, 2) to the convex hull of the feet in contact (T, n, 2).

    Positive inside (distance to the nearest edge line), negative outside (distance to the hull). With
    fewer than 3 non-collinear contacts the hull is a segment or a point and the distance is <= 0. With no
    contact at all the distance is minus the distance to the nearest foot.

    Written by hand because the hull changes every sample: all leg pairs are tested as hull edges at once
    (n is small), which keeps the whole trace one numpy expression instead of a Python loop over time.
    """
    t, n, _ = feet.shape
    pairs = np.array(list(combinations(range(n), 2)))
    a, b = feet[:, pairs[:, 0]], feet[:, pairs[:, 1]]  # (T, P, 2)
    both = contact[:, pairs[:, 0]] & contact[:, pairs[:, 1]]  # (T, P)
    e = b - a
    elen = np.maximum(np.linalg.norm(e, axis=-1), _EPS)
    side = _cross(e[:, :, None, :], feet[:, None, :, :] - a[:, :, None, :]) / elen[..., None]  # (T, P, n)
    side = np.where(contact[:, None, :], side, 0.0)
    tol = 1e-7
    pos = (side > tol).any(-1)
    neg = (side < -tol).any(-1)
    edge = both & (pos ^ neg)  # all other contacts strictly on one side (and at least one off the line)
    interior = np.where(pos, 1.0, -1.0)
    dline = interior * _cross(e, point[:, None, :] - a) / elen  # positive towards the interior
    has_area = edge.any(-1)
    inside = has_area & np.all(np.where(edge, dline >= 0, True), axis=-1)
    d_in = np.where(edge, dline, np.inf).min(-1)
    seg = np.where(both, _segment_distance(point[:, None, :], a, b), np.inf).min(-1)
    pt_all = np.linalg.norm(feet - point[:, None, :], axis=-1)
    pt = np.where(contact, pt_all, np.inf).min(-1)
    d_out = np.minimum(seg, pt)
    none = ~contact.any(-1)
    d_out = np.where(none, pt_all.min(-1), d_out)
    return np.asarray(np.where(inside, d_in, -d_out))


def inscribed_radius(points: NDArray[np.float64]) -> float:
    """Radius of the largest circle inside the convex hull of 2-D points (Chebyshev centre, by LP)."""
    hull = ConvexHull(points)
    a, b = hull.equations[:, :2], hull.equations[:, 2]
    norms = np.linalg.norm(a, axis=1)
    res = linprog(c=[0, 0, -1], A_ub=np.c_[a, norms], b_ub=-b, bounds=[(None, None), (None, None), (0, None)])
    if not res.success:
        raise ValueError(f"inscribed circle LP failed: {res.message}")
    return float(res.x[2])


def project_along_gravity(p: NDArray[np.float64], gravity: NDArray[np.float64]) -> NDArray[np.float64]:
    """Project 3-D points (..., 3) along gravity onto the ground plane z = 0; returns (..., 2)."""
    g = np.asarray(gravity, dtype=float)
    s = p[..., 2] / g[2]
    return np.asarray(p[..., :2] - s[..., None] * g[:2])
