"""Detachable connectors: a lock's holding capacities, its loads from the joint wrench, utilisation, dwell filter.

Every joint module is joined to the module after it by a lock (the method's spring-loaded protrusion lock).
The lock sits at the joint (the joint frame's origin) and transmits the joint's wrench: the parent-on-child
reaction force and moment of the Trace (`joint_force`, `joint_moment`, in the joint frame), motor torque
included. Its frame: the axial direction `a` is the direction in which the modules are plugged together,
from the joint along the chain to the module after it (`Joint.connector_axis`, in the joint frame); shear is
the force perpendicular to `a`, torsion the moment about `a`, bending the moment perpendicular to `a`.
Pull-out is the tension along `a` only: the parent pulling the child towards itself (F . a < 0); compression
does not open a lock. docs/connectors.md gives the model, the defaults and how to measure a lock.

Pure numpy, importable by sim/ (detachment) and objectives/ (utilisation, constraint, objective).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, Field

from modgait.core.numeric import dot3
from modgait.core.validation import STRICT

__all__ = ["CONNECTOR_FIELDS", "ConnectorLoads", "ConnectorOverride", "ConnectorSpec", "DwellFilter",
           "capacities", "connector_utilisation", "dwell_filter", "dwell_samples", "first_exceedance",
           "resolve_wrench", "utilisation"]

F64 = NDArray[np.float64]
# Samples resolved at a time by connector_utilisation: the temporaries stay in cache instead of each being fresh
# memory (in a batch 0.87 -> 0.71 us per simulated step; docs/engines.md).
_BLOCK_ROWS = 1024

# Input limits (docs/robot.md, docs/connectors.md): far beyond any lock of a legged modular robot, so that a
# typo (1e308) is refused rather than silently disabling the check.
Force = Annotated[float, Field(gt=0, le=1.0e6)]
Moment = Annotated[float, Field(gt=0, le=1.0e5)]
Dwell = Annotated[float, Field(ge=0, le=1.0)]
BendingStiffness = Annotated[float, Field(gt=0, le=1.0e7)]
AxialStiffness = Annotated[float, Field(gt=0, le=1.0e10)]
Backlash = Annotated[float, Field(ge=0, le=0.2)]


class ConnectorSpec(BaseModel):
    """A lock's holding capacities (each load case alone), its response time and optional compliance.

    `dwell_s`: how long a load must exceed the capacity before the lock opens. The compliance fields are
    None for a rigid lock (the simulation then welds the modules together).
    """

    model_config = STRICT

    pull_out_n: Force
    shear_n: Force
    bending_nm: Moment
    torsion_nm: Moment
    dwell_s: Dwell = 0.020
    stiffness_bending_nm_per_rad: BendingStiffness | None = None
    stiffness_axial_n_per_m: AxialStiffness | None = None
    backlash_rad: Backlash | None = None


class ConnectorOverride(BaseModel):
    """Some fields of a ConnectorSpec laid over a module's lock (a robot TOML's `connectors` or a leg's `connector`)."""

    model_config = STRICT

    pull_out_n: Force | None = None
    shear_n: Force | None = None
    bending_nm: Moment | None = None
    torsion_nm: Moment | None = None
    dwell_s: Dwell | None = None
    stiffness_bending_nm_per_rad: BendingStiffness | None = None
    stiffness_axial_n_per_m: AxialStiffness | None = None
    backlash_rad: Backlash | None = None

    def apply(self, spec: ConnectorSpec) -> ConnectorSpec:
        """`spec` with the fields given here replaced."""
        return spec.model_copy(update=self.model_dump(exclude_unset=True))


CONNECTOR_FIELDS: tuple[str, ...] = tuple(ConnectorSpec.model_fields)


@dataclass(frozen=True)
class ConnectorLoads:
    """A wrench resolved in the connector frame, each (T, n_connectors): pull-out (>= 0), shear, bending, torsion."""

    pull_out_n: F64
    shear_n: F64
    bending_nm: F64
    torsion_nm: F64


def resolve_wrench(force: F64, moment: F64, axial: F64) -> ConnectorLoads:
    """The parent-on-child force and moment (..., n, 3) at each connector resolved about its axial unit vector (n, 3).

    pull-out = max(0, -F . a) (tension only), shear = |F - (F . a) a|, torsion = |M . a|,
    bending = |M - (M . a) a|.
    """
    a = np.asarray(axial, dtype=float)
    f, m = np.asarray(force, dtype=float), np.asarray(moment, dtype=float)
    # dot3: einsum's values to the bit, several times faster. Where it gives -0.0 for einsum's +0.0, fa and ma
    # enter only as max(-fa, 0) (+0.0 either way: np.maximum gives its second operand between equal zeros),
    # fa * fa, ma * ma and |ma|, so every load is the same to the bit. The rest in place: the same operations
    # in the same order without a temporary array each.
    fa, ma, f2, m2 = dot3(f, a), dot3(m, a), dot3(f, f), dot3(m, m)
    sq = fa * fa
    shear = np.sqrt(np.maximum(np.subtract(f2, sq, out=f2), 0.0, out=f2), out=f2)
    bending = np.sqrt(np.maximum(np.subtract(m2, np.multiply(ma, ma, out=sq), out=m2), 0.0, out=m2), out=m2)
    return ConnectorLoads(pull_out_n=np.maximum(np.negative(fa, out=fa), 0.0, out=fa), shear_n=shear,
                          bending_nm=bending, torsion_nm=np.abs(ma, out=ma))


def capacities(specs: Sequence[ConnectorSpec]) -> F64:
    """(4, n) capacities of the connectors in the order of ConnectorLoads: pull-out, shear, bending, torsion."""
    return np.array([[s.pull_out_n for s in specs], [s.shear_n for s in specs], [s.bending_nm for s in specs],
                     [s.torsion_nm for s in specs]], dtype=float).reshape(4, len(specs))


def utilisation(loads: ConnectorLoads, specs: Sequence[ConnectorSpec]) -> F64:
    """u = max(pull-out / capacity, shear / capacity, bending / capacity, torsion / capacity), (T, n).

    Each capacity is the lock's holding load in that case alone (how a user measures it); the largest ratio
    is what the measurements support without a combined-load test (docs/connectors.md).
    """
    cap = capacities(specs)
    u: F64 = loads.pull_out_n / cap[0]
    ratio = np.empty_like(u)
    for load, c in ((loads.shear_n, cap[1]), (loads.bending_nm, cap[2]), (loads.torsion_nm, cap[3])):
        np.maximum(u, np.divide(load, c, out=ratio), out=u)  # np.maximum.reduce's order, without stacking
    return u


def dwell_samples(dwell_s: float, dt: float) -> int:
    """Samples a load must exceed for: the dwell in whole steps of dt, rounded up (at least 1)."""
    return max(1, math.ceil(dwell_s / dt - 1e-9))


def dwell_filter(u: F64, windows: Sequence[int]) -> F64:
    """Filtered utilisation (T, n): at sample t the smallest u over its last windows[j] samples (t - w + 1 ... t).

    Filtered u > 1 exactly when u exceeded 1 at every sample of a whole dwell. Before a whole window of samples
    exists (t < w - 1) the value is 0: the lock has not been loaded for a whole dwell yet.
    """
    u = np.asarray(u, dtype=float)
    out = np.zeros_like(u)
    n = u.shape[0]
    for w in sorted(set(windows)):
        cols = [j for j, wj in enumerate(windows) if wj == w]
        if n >= w:
            # w - 1 elementwise minima of shifted slices (a reduction over a sliding_window_view is several times
            # slower); np.minimum propagates NaN like the online filter (scipy's minimum_filter1d does not).
            sel = slice(None) if len(cols) == u.shape[1] else cols
            x = u[:, sel]
            m = x[w - 1:].copy()
            for k in range(1, w):
                np.minimum(m, x[w - 1 - k:n - k], out=m)
            out[w - 1:, sel] = m
    return out


class DwellFilter:
    """The dwell filter step by step (for a simulation that opens locks as it runs); `update` gives exactly
    the values of `dwell_filter` on the samples seen so far."""

    def __init__(self, windows: Sequence[int]) -> None:
        w = np.asarray(windows, dtype=int)
        if w.ndim != 1 or np.any(w < 1):
            raise ValueError("windows: one whole number >= 1 per connector")
        self.windows = w
        self._groups = [(int(k), np.flatnonzero(w == k)) for k in sorted(set(w.tolist()))]
        self._buf = np.zeros((int(w.max(initial=1)), len(w)))
        self._count = 0

    def reset(self) -> None:
        """Forget every sample (a new simulation)."""
        self._buf[:] = 0.0
        self._count = 0

    def update(self, u_t: F64) -> F64:
        """Take the utilisation of one sample (n,) and return its filtered value (n,)."""
        size = self._buf.shape[0]
        self._buf[self._count % size] = u_t
        self._count += 1
        out = np.zeros(len(self.windows))
        for w, cols in self._groups:
            if self._count >= w:
                rows = (self._count - 1 - np.arange(w)) % size
                out[cols] = self._buf[np.ix_(rows, cols)].min(axis=0)
        return out


def first_exceedance(filtered: F64, start: int = 0) -> int | None:
    """The first sample at or after `start` at which any connector's filtered u exceeds 1 (None: never)."""
    over = np.asarray(filtered[start:] > 1.0).any(axis=-1)
    return int(start + np.argmax(over)) if over.any() else None


def connector_utilisation(force: F64, moment: F64, axial: F64, specs: Sequence[ConnectorSpec], dt: float) -> F64:
    """Filtered utilisation (T, n) of the connectors from the joint wrenches (T, n, 3) sampled every dt."""
    f, m = np.asarray(force, dtype=float), np.asarray(moment, dtype=float)
    u = np.empty(f.shape[:-1])
    for i in range(0, f.shape[0], _BLOCK_ROWS):  # each sample's value does not depend on the blocks
        u[i:i + _BLOCK_ROWS] = utilisation(resolve_wrench(f[i:i + _BLOCK_ROWS], m[i:i + _BLOCK_ROWS], axial), specs)
    return dwell_filter(u, [dwell_samples(s.dwell_s, dt) for s in specs])
