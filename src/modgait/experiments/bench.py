"""Throughput benchmarks measured side by side in one run (`modgait bench`)."""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np

from modgait.core.errors import UserError
from modgait.optimize.bench import bench_default_optimisation
from modgait.problem.config import ProblemConfig
from modgait.problem.evaluator import Evaluator
from modgait.sim.base import MAX_WALK_S, SimSettings

BENCH_SEED = 20240607
MAX_BENCH_EVALS = 100_000
MAX_WORKERS = 4096


def _workers(workers: int) -> int:
    if not 0 <= workers <= MAX_WORKERS:
        raise UserError(f"--workers: {workers} must be 0 (all cores) .. {MAX_WORKERS}")
    return workers if workers > 0 else (os.cpu_count() or 1)


def check_batch(n: int, seconds: float) -> None:
    """UserError unless the batch is 1 .. MAX_BENCH_EVALS gaits of a walking time SimSettings accepts."""
    if not 1 <= n <= MAX_BENCH_EVALS:
        raise UserError(f"--n: {n} gaits; the batch needs 1 .. {MAX_BENCH_EVALS}")
    if not (math.isfinite(seconds) and 0 < seconds <= MAX_WALK_S):
        raise UserError(f"--seconds: {seconds:g} must be in (0, {MAX_WALK_S:g}] s of walking per gait")


def bench_problem(engine: str, seconds: float) -> ProblemConfig:
    """The benchmark workload: hexapod, tripod, flat, each gait simulated for `seconds` of walking."""
    sim = SimSettings(cycles=20.0, max_walk_s=seconds, settle_s=0.0, startup_hold_s=0.25)
    return ProblemConfig(robot="hexapod", engine=engine, gait={"pattern": "tripod"}, sim=sim)  # type: ignore[arg-type]


def random_batch(ev: Evaluator, n: int, seed: int = BENCH_SEED) -> np.ndarray:
    """n uniformly random decision vectors within the bounds (fixed seed)."""
    rng = np.random.default_rng(seed)
    return ev.lower + rng.random((n, ev.n_var)) * (ev.upper - ev.lower)


def bench_evaluate(n: int = 91, seconds: float = 10.0, workers: int = 0, engine: str = "mujoco") -> dict[str, Any]:
    """Evaluations/s end to end vs the raw engine step rate of the same model and controls."""
    check_batch(n, seconds)
    w = _workers(workers)
    ev = Evaluator(bench_problem(engine, seconds))
    xs = random_batch(ev, n)
    ev.evaluate(xs[:2], n_workers=w)  # warm up (model compile, thread pool)
    t0 = time.perf_counter()
    res = ev.evaluate(xs, n_workers=w)
    wall = time.perf_counter() - t0
    steps = sum(ev.schedule(x).n_steps for x in xs)
    targets = [ev.plan(x).q_target for x in xs]
    raw = ev.backend.raw_step_rate(targets, w)
    bare = ev.backend.raw_step_rate(targets, w, with_sensors=False)
    e2e = steps / wall
    return {"engine": engine, "workers": w, "n_evals": n, "sim_seconds_each": seconds, "wall_s": wall,
            "evals_per_s": n / wall, "end_to_end_steps_per_s": e2e, "raw_steps_per_s": raw,
            "ratio": e2e / raw, "sensorless_steps_per_s": bare, "sensor_cost_share": 1 - raw / bare,
            "failed": sum(r.metrics.status != "ok" for r in res)}


def bench_engines(n: int = 91, seconds: float = 10.0, workers: int = 0) -> dict[str, Any]:
    """The same batch on MuJoCo and PyBullet, one after the other in one run."""
    check_batch(n, seconds)
    _workers(workers)
    mj = bench_evaluate(n, seconds, workers, "mujoco")
    pb = bench_evaluate(n, seconds, workers, "pybullet")
    return {"n_evals": n, "workers": mj["workers"], "mujoco_evals_per_s": mj["evals_per_s"],
            "pybullet_evals_per_s": pb["evals_per_s"], "ratio": mj["evals_per_s"] / pb["evals_per_s"],
            "mujoco_raw_steps_per_s": mj["raw_steps_per_s"], "pybullet_raw_steps_per_s": pb["raw_steps_per_s"]}


def bench_optimize(workers: int = 0, engine: str = "mujoco") -> dict[str, Any]:
    """Time the paper's default optimisation (delegates to modgait.optimize)."""
    return bench_default_optimisation(workers=_workers(workers), engine=engine)
