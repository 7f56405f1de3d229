"""Per-solution time series for the report: gait diagram intervals and load / torque / connector utilisation curves,
downsampled.

Each solution is re-simulated (the evaluation is deterministic, so this reproduces the stored metrics; the
stored and re-computed f_load are both kept as a check). Traces are reduced as soon as the engine hands
them over, so a whole Pareto set never sits in memory. Downsampling to about `n_samples` points per curve
uses blocks of consecutive control steps: the load curve keeps each block's mean and maximum, the torque and
utilisation curves each block's maximum (peaks stay visible). The utilisation is the dwell-filtered one of
docs/connectors.md, per joint role the largest over the legs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modgait.gait.generator import JointPlan
from modgait.objectives.metrics import Geometry, connector_series
from modgait.problem.config import ProblemConfig
from modgait.problem.evaluator import Evaluator
from modgait.robot.multibody import MultiBody
from modgait.sim.trace import Trace

ROLES = ("yaw", "hip", "knee")


def bool_intervals(mask: NDArray[np.bool_], dt: float) -> list[list[float]]:
    """[[t_start, t_end], ...] (s) of the runs of True in a 1-D mask sampled every dt."""
    m = np.asarray(mask, dtype=bool).astype(np.int8)
    if m.size == 0:
        return []
    d = np.diff(np.r_[0, m, 0])
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [[round(float(a * dt), 4), round(float(b * dt), 4)] for a, b in zip(starts, ends, strict=True)]


def block_reduce(v: NDArray[np.float64], n_samples: int, how: str = "max") -> NDArray[np.float64]:
    """Reduce a (T, ...) series to at most n_samples blocks of consecutive rows (block mean or max)."""
    t = v.shape[0]
    if t == 0:
        return v
    size = max(1, int(np.ceil(t / n_samples)))
    nb = int(np.ceil(t / size))
    pad = nb * size - t
    if pad:
        v = np.concatenate([v, np.repeat(v[-1:], pad, axis=0)])
    b = v.reshape((nb, size) + v.shape[1:])
    return np.asarray(b.max(axis=1) if how == "max" else b.mean(axis=1))


def _round(a: NDArray[np.float64], digits: int = 4) -> list[Any]:
    out: list[Any] = np.round(np.asarray(a, dtype=float), digits).tolist()
    return out


def _per_role(v: NDArray[np.float64], roles: NDArray[np.str_]) -> NDArray[np.float64]:
    """(T, n_joints) -> (T, len(ROLES)): per joint role the largest value over the legs (0 without that role)."""
    return np.column_stack([v[:, roles == r].max(axis=1) if np.any(roles == r) else np.zeros(len(v))
                            for r in ROLES])


def reduce_trace(tr: Trace, plan: JointPlan, robot: MultiBody, geometry: Geometry,
                 n_samples: int) -> dict[str, Any]:
    """The report's curves of one trace (see the module docstring)."""
    w = tr.window()
    dt = float(tr.dt)
    f = tr.joint_force[w]
    load_t = np.sqrt(np.einsum("tjk,tjk->tj", f, f)).sum(-1) / geometry.weight_n
    roles = np.array([j.role for j in robot.joints])
    per_role = _per_role(np.abs(tr.tau_demand[w]), roles)
    util = _per_role(connector_series(tr, geometry)[w], roles)
    n = load_t.shape[0]
    size = max(1, int(np.ceil(n / n_samples)))
    t = np.arange(0, n, size) * dt
    contact = tr.foot_contact[w]
    swing = plan.swing[: n]
    return {
        "dt": dt,
        "t": _round(t, 3),
        "load": _round(block_reduce(load_t, n_samples, "mean")),
        "load_max": _round(block_reduce(load_t, n_samples, "max")),
        "torque": {r: _round(block_reduce(per_role[:, i], n_samples, "max"), 3) for i, r in enumerate(ROLES)},
        "utilisation": {r: _round(block_reduce(util[:, i], n_samples, "max"), 3) for i, r in enumerate(ROLES)},
        "swing": [bool_intervals(swing[:, i], dt) for i in range(swing.shape[1])],
        "contact": [bool_intervals(contact[:, i], dt) for i in range(contact.shape[1])],
        "duration_s": round(n * dt, 4),
        "period_s": round(float(plan.timing.period_s), 4),
        "load_mean": float(load_t.mean()) if n else float("nan"),
    }


def solution_curves(problem: ProblemConfig, xs: Sequence[NDArray[np.float64]] | NDArray[np.float64],
                    n_samples: int = 200, n_workers: int = 1) -> list[dict[str, Any]]:
    """Re-simulate each decision vector and return its reduced curves (a failed plan gives an empty dict)."""
    ev = Evaluator(problem)

    def consume(_: int, plan: JointPlan, tr: Trace) -> dict[str, Any]:
        if tr.status != "ok":
            return {"status": tr.status}
        d = reduce_trace(tr, plan, ev.robot, ev.geometry, n_samples)
        d["status"] = "ok"
        return d

    done = ev.rollout(np.atleast_2d(np.asarray(xs, dtype=float)), n_workers, consume)
    return [d if d is not None else {} for d in done]
