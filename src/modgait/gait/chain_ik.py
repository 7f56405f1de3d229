"""Numerical IK of any serial leg chain: damped least squares with joint limits and a posture term, vectorised.

Legs with the same joint axes form a `ChainGroup`; forward kinematics, the Jacobian and each damped least-squares
step run on whole arrays (time x legs x joints). A step minimises

    |p*(t) - fk(q)|^2 + w^2 |q - q_posture|^2

(w = POSTURE_WEIGHT_M: the posture term holds a redundant chain near its standing pose and barely moves the foot,
about w^2 |dq| / sigma ~ 1e-5 m) with Levenberg-Marquardt damping lambda^2 = |e|^2 / 2 + LAMBDA_MIN^2 (Sugihara's
rule: robust near singular poses and for unreachable targets, whose closest reachable point is the fixed point).
Joint limits are an active set: a joint at a limit that the descent direction pushes further out is frozen for
that step; every step is clipped into the ranges. A time series is solved warm-started from the previous time step (in
blocks, coarse steps first: solve_series), so a path keeps its branch.

A chain of the module catalogue lies along x and turns about coordinate axes (the fast path: plane rotations of
the frame's columns); a chain read from a URDF may have any offsets and axes (`ChainGroup.general`: rotation
matrices by Rodrigues' formula).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from modgait.robot.multibody import LegKinematics, MultiBody

F64 = NDArray[np.float64]
POSTURE_WEIGHT_M = 1e-3  # m per rad: the posture term's weight against the foot error
LAMBDA_MIN_M = 3e-4  # damping floor (m); the posture term damps as well
MAX_STEP_RAD = 0.5  # a step moves no joint further than this
TOL_RAD = 1e-6  # converged when no joint moves more than this in a step
SEQUENTIAL = 48  # a series this short is solved in sequence (warm-started block by block) ...
BLOCK = 4  # ... BLOCK steps at a time
COARSE = 8  # a longer one: every COARSE-th step first, then the steps in between from them, at once
ITER_SERIES = 60  # iteration cap per block (a block converges in a few)
ITER_POINTS = 300  # iteration cap per isolated target (from a seed far away)


@dataclass(frozen=True)
class ChainGroup:
    """Legs whose joints turn about the same axes, stacked: segments and ranges (n_legs, n_joints)."""

    legs: tuple[int, ...]  # indices into MultiBody.legs
    axis_index: tuple[int, ...]  # per joint: 0 = x, 1 = y, 2 = z of its body frame
    axis_sign: tuple[float, ...]  # per joint: +1 or -1 (pitch turns about -y so that positive lifts)
    segments: F64  # (L, J) joint j to joint j + 1, the last to the foot centre
    lo: F64  # (L, J) joint ranges
    hi: F64
    joint_ids: NDArray[np.int64]  # (L, J) columns in the robot's joint vector
    general: bool = False  # any axes and offsets (axis_vec, offsets), not coordinate axes along x
    axis_vec: F64 | None = None  # (J, 3) unit axes in the leg frame (general chains)
    offsets: F64 | None = None  # (L, J, 3) joint j to joint j + 1, the last to the foot centre (general chains)

    @property
    def n_joints(self) -> int:
        """Joints per leg."""
        return len(self.axis_index)

    @property
    def links(self) -> F64:
        """What the forward kinematics walks along, one row per leg: segments (L, J) or offsets (L, J, 3)."""
        return self.offsets if self.general and self.offsets is not None else self.segments

    def first(self, j: int) -> ChainGroup:
        """The chain of the first j joints (its 'foot' is joint j)."""
        return dataclasses.replace(
            self, axis_index=self.axis_index[:j], axis_sign=self.axis_sign[:j], segments=self.segments[:, :j],
            lo=self.lo[:, :j], hi=self.hi[:, :j], joint_ids=self.joint_ids[:, :j],
            axis_vec=None if self.axis_vec is None else self.axis_vec[:j],
            offsets=None if self.offsets is None else self.offsets[:, :j])


def _axis_code(axis: tuple[float, float, float]) -> tuple[int, float]:
    k = int(np.argmax(np.abs(axis)))
    return k, float(np.sign(axis[k]))


def chain_groups(robot: MultiBody, legs: list[int]) -> list[ChainGroup]:
    """The given legs grouped by their joint axes (one group per distinct chain shape)."""
    by_axes: dict[tuple[tuple[float, float, float], ...], list[int]] = {}
    for i in legs:
        by_axes.setdefault(robot.legs[i].axes, []).append(i)
    out = []
    for axes, members in by_axes.items():
        codes = [_axis_code(a) for a in axes]
        kin: list[LegKinematics] = [robot.legs[i] for i in members]
        ranges = np.array([[robot.joints[j].range_rad for j in leg.joint_ids] for leg in kin], dtype=float)
        coordinate = all(sum(c != 0.0 for c in a) == 1 and max(abs(c) for c in a) == 1.0 for a in axes)
        general = not coordinate or not all(leg.along_x for leg in kin)
        out.append(ChainGroup(tuple(members), tuple(c[0] for c in codes), tuple(c[1] for c in codes),
                              np.array([leg.segments_m for leg in kin], dtype=float), ranges[..., 0],
                              ranges[..., 1], np.array([leg.joint_ids for leg in kin], dtype=np.int64),
                              general=general,
                              axis_vec=np.array(axes, dtype=float) if general else None,
                              offsets=np.array([leg.offsets() for leg in kin], dtype=float) if general else None))
    return out


def chain_fk(g: ChainGroup, q: F64) -> F64:
    """Foot centres (..., L, 3) in the leg frames for joint angles q (..., L, J)."""
    return _fk(g, g.links, q, jacobian=False)[0]


def _fk(g: ChainGroup, segments: F64, q: F64, jacobian: bool) -> tuple[F64, F64 | None]:
    """Foot centres (..., R, 3) for q (..., R, J) with segments (R, J) per row R (general chains: offsets
    (R, J, 3)); with `jacobian`, also the Jacobian d foot / d q (..., R, 3, J)."""
    if g.general:
        return _fk_general(g, segments, q, jacobian)
    lead = q.shape[:-1]
    cols = [np.zeros(lead + (3,)) for _ in range(3)]  # the current body frame's axes, in the leg frame
    for i in range(3):
        cols[i][..., i] = 1.0
    p = np.zeros(lead + (3,))
    pos: list[F64] = []
    axes: list[F64] = []
    for j, (k, sgn) in enumerate(zip(g.axis_index, g.axis_sign, strict=True)):
        if jacobian:
            pos.append(p)
            axes.append(sgn * cols[k])
        phi = sgn * q[..., j, None]
        c, s = np.cos(phi), np.sin(phi)
        a, b = (k + 1) % 3, (k + 2) % 3
        cols[a], cols[b] = c * cols[a] + s * cols[b], c * cols[b] - s * cols[a]
        p = p + segments[:, j, None] * cols[0]
    if not jacobian:
        return p, None
    return p, _jacobian(p, pos, axes)


def _jacobian(p: F64, pos: list[F64], axes: list[F64]) -> F64:
    """d foot / d q (..., R, 3, J) of revolute joints at pos[j] about axes[j] (leg frame), foot at p."""
    w = np.stack(axes, axis=-2)
    r = p[..., None, :] - np.stack(pos, axis=-2)
    jac = _cross(w, r)  # (..., R, J, 3): d foot / d q_j = w_j x (foot - p_j)
    return np.swapaxes(jac, -1, -2)


def _fk_general(g: ChainGroup, offsets: F64, q: F64, jacobian: bool) -> tuple[F64, F64 | None]:
    """_fk for any axes (g.axis_vec) and offsets (R, J, 3): each joint a rotation by Rodrigues' formula."""
    assert g.axis_vec is not None
    lead = q.shape[:-1]
    rot = np.broadcast_to(np.eye(3), lead + (3, 3))
    p = np.zeros(lead + (3,))
    pos: list[F64] = []
    axes: list[F64] = []
    for j in range(g.n_joints):
        a = g.axis_vec[j]
        k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        if jacobian:
            pos.append(p)
            axes.append(rot @ a)
        qj = q[..., j, None, None]
        rot = rot @ (np.eye(3) + np.sin(qj) * k + (1.0 - np.cos(qj)) * (k @ k))
        p = p + (rot @ offsets[:, j, :, None])[..., 0]
    if not jacobian:
        return p, None
    return p, _jacobian(p, pos, axes)


def _cross(a: F64, b: F64) -> F64:
    """a x b over the last axis (np.cross without its axis handling, which costs more than the product here)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _solve3(a: F64, b: F64) -> F64:
    """x with a x = b for symmetric positive definite 3x3 a (..., 3, 3), b (..., 3): Cramer's rule, vectorised."""
    c0 = _cross(a[..., 1, :], a[..., 2, :])
    c1 = _cross(a[..., 2, :], a[..., 0, :])
    c2 = _cross(a[..., 0, :], a[..., 1, :])
    det = np.einsum("...i,...i->...", a[..., 0, :], c0)
    adj = np.stack([c0, c1, c2], axis=-1)  # inverse = adj / det (a is symmetric)
    return np.asarray(np.einsum("...ij,...j->...i", adj, b) / det[..., None])


def dls(g: ChainGroup, target: F64, q0: F64, posture: F64, max_iter: int) -> tuple[F64, F64]:
    """Damped least squares from q0 (N, L, J) towards target (N, L, 3); posture (N or 1, L, J). Returns q and the
    remaining foot error |target - fk(q)| (N, L)."""
    q = np.clip(np.array(q0, dtype=float), g.lo, g.hi)
    posture = np.broadcast_to(posture, q.shape)
    w2 = POSTURE_WEIGHT_M**2
    eye = np.eye(3)
    active = np.ones(q.shape[:-1], dtype=bool)
    for _ in range(max_iter):
        idx = np.nonzero(active)
        if idx[0].size == 0:
            break
        qa = q[idx]  # (M, J): the elements still moving
        lo, hi = g.lo[idx[1]], g.hi[idx[1]]
        foot, jac = _fk(g, g.links[idx[1]], qa, jacobian=True)
        assert jac is not None
        e = target[idx] - foot
        grad = np.einsum("mij,mi->mj", jac, e) + w2 * (posture[idx] - qa)  # descent direction
        blocked = ((qa <= lo) & (grad < 0)) | ((qa >= hi) & (grad > 0))
        jac = np.where(blocked[:, None, :], 0.0, jac)
        grad = np.where(blocked, 0.0, grad)
        damp = 0.5 * np.einsum("mi,mi->m", e, e) + LAMBDA_MIN_M**2 + w2
        a = np.einsum("mij,mkj->mik", jac, jac) + damp[:, None, None] * eye
        jg = np.einsum("mij,mj->mi", jac, grad)
        dq = (grad - np.einsum("mij,mi->mj", jac, _solve3(a, jg))) / damp[:, None]
        big = np.abs(dq).max(axis=-1, keepdims=True)
        dq = np.where(big > MAX_STEP_RAD, dq * (MAX_STEP_RAD / np.maximum(big, 1e-300)), dq)
        qn = np.clip(qa + dq, lo, hi)
        q[idx] = qn
        active[idx] = np.abs(qn - qa).max(axis=-1) > TOL_RAD
    return q, np.linalg.norm(target - chain_fk(g, q), axis=-1)


def solve_series(g: ChainGroup, targets: F64, q_start: F64, posture: F64) -> tuple[F64, F64]:
    """Joint angles (T, L, J) following foot targets (T, L, 3) in time order, from q_start (L, J); foot error (T, L).

    Up to SEQUENTIAL steps are solved in blocks of BLOCK, each block starting from the solution of the step before
    it. A longer series first solves every COARSE-th step so (recursively); the steps in between start from their
    neighbours' solutions, interpolated, and are solved at once.
    """
    n = targets.shape[0]
    if n <= SEQUENTIAL:
        q = np.empty((n,) + q_start.shape)
        err = np.empty(targets.shape[:-1])
        prev = np.asarray(q_start, dtype=float)
        for b in range(0, n, BLOCK):
            tb = targets[b:b + BLOCK]
            q[b:b + len(tb)], err[b:b + len(tb)] = dls(g, tb, np.broadcast_to(prev, (len(tb),) + prev.shape),
                                                       posture[None], ITER_SERIES)
            prev = q[b + len(tb) - 1]
        return q, err
    coarse = np.unique(np.r_[np.arange(0, n, COARSE), n - 1])
    qc, _ = solve_series(g, targets[coarse], q_start, posture)
    t = np.arange(n)
    k = np.clip(np.searchsorted(coarse, t, side="right") - 1, 0, len(coarse) - 2)
    w = ((t - coarse[k]) / (coarse[k + 1] - coarse[k]))[:, None, None]
    return dls(g, targets, (1.0 - w) * qc[k] + w * qc[k + 1], posture[None], ITER_SERIES)


def seeds(g: ChainGroup, n_halton: int = 40) -> F64:
    """Starting points (S, L, J) for isolated targets: the zero pose, two spider poses (first pitch joint up, the
    later ones folding down) and a Halton sequence over the joint ranges (deterministic)."""
    pitch = np.array([k == 1 for k in g.axis_index])
    first = pitch & (np.cumsum(pitch) == 1)
    later = pitch & ~first
    spider = []
    for up, fold in ((0.5, -2.1), (1.0, -1.5)):
        s = np.zeros(g.n_joints)
        s[first] = up
        s[later] = fold / max(1, int(later.sum()))
        spider.append(s)
    h = halton(n_halton, g.n_joints)
    fixed = np.array([np.zeros(g.n_joints), *spider])
    return np.concatenate([np.broadcast_to(fixed[:, None, :], (len(fixed),) + g.lo.shape),
                           g.lo[None] + h[:, None, :] * (g.hi - g.lo)[None]])


def halton(n: int, d: int) -> F64:
    """The first n points (after the origin) of the d-dimensional Halton sequence in [0, 1)^d, unscrambled.

    (scipy.stats.qmc has it, but importing scipy.stats costs most of a second in every worker.)
    """
    primes = (2, 3, 5, 7, 11, 13)[:d]
    out = np.zeros((n, d))
    for j, base in enumerate(primes):
        for i in range(n):
            k, f, x = i + 1, 1.0, 0.0
            while k:
                f /= base
                x += f * (k % base)
                k //= base
            out[i, j] = x
    return out


def solve_points(g: ChainGroup, targets: F64) -> tuple[F64, F64]:
    """Every converged solution (S, N, L, J) for isolated targets (N, L, 3), one per seed, and its foot error
    (S, N, L); each seed is its own posture reference (then each solution is its own, to polish the posture term's
    small pull away from the target), so each solution is the one nearest its seed."""
    s = seeds(g)
    n = targets.shape[0]
    q0 = np.broadcast_to(s[:, None], (len(s), n) + s.shape[1:]).reshape((-1,) + s.shape[1:])
    tgt = np.broadcast_to(targets[None], (len(s),) + targets.shape).reshape((-1,) + targets.shape[1:])
    q, _ = dls(g, tgt, q0, q0, ITER_POINTS)
    q, err = dls(g, tgt, q, q, ITER_SERIES)
    return q.reshape((len(s), n) + s.shape[1:]), err.reshape((len(s), n, s.shape[1]))


def joint_heights(g: ChainGroup, q: F64) -> F64:
    """Height (leg frame z) of every joint after the first and of the foot, (..., L, J): a pose's clearance."""
    lead = q.shape[:-1]
    out = np.empty(lead + (g.n_joints,))
    for j in range(1, g.n_joints):
        out[..., j - 1] = chain_fk(g.first(j), q[..., :j])[..., 2]
    out[..., -1] = chain_fk(g, q)[..., 2]
    return out
