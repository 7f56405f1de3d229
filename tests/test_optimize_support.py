"""Shared helpers of the optimize/store tests (no tests here): tiny configs and a fault-injecting backend.

FaultyBackend is the real MuJoCo backend with injected faults for chosen decision vectors. The vectors are
identified by the CRC32 of their joint-target array (what a backend sees); the fault plan is a JSON file named
by $MODGAIT_TEST_FAULTS: {"<crc>": {"kind": "raise" | "nan" | "hang" | "die" | "slow", ...}}.
"""

from __future__ import annotations

import json
import os
import time
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from modgait.problem.config import ProblemConfig
from modgait.problem.evaluator import Evaluator
from modgait.problem.optimize_config import OptimizeConfig
from modgait.sim.base import Consumer, SimSettings, register_backend
from modgait.sim.mujoco_backend import MujocoBackend

FAULTS_ENV = "MODGAIT_TEST_FAULTS"
FAULTY = "faulty"
register_backend(FAULTY, "tests.test_optimize_support:FaultyBackend")


def target_crc(target: np.ndarray) -> str:
    """Stable identity of a joint-target array."""
    return str(zlib.crc32(np.ascontiguousarray(target, dtype=float).tobytes()))


def _plan() -> dict[str, dict[str, Any]]:
    path = os.environ.get(FAULTS_ENV)
    if not path or not Path(path).exists():
        return {}
    return json.loads(Path(path).read_text())  # type: ignore[no-any-return]


class FaultyBackend(MujocoBackend):
    """MuJoCo with faults injected for marked joint-target arrays (raise, NaN trace, hang, worker death, slow)."""

    name = FAULTY

    def simulate(self, targets: Sequence[np.ndarray], walk_start: Sequence[int], n_workers: int = 1,
                 consume: Consumer | None = None) -> list[Any]:
        plan = _plan()
        marks = {i: plan[c] for i, c in enumerate(target_crc(t) for t in targets) if c in plan}
        for f in marks.values():
            if f["kind"] == "raise":
                raise RuntimeError("injected fault: engine raised")
            if f["kind"] == "die":
                flag = Path(f["flag"])
                if not flag.exists():
                    flag.write_text("died once")
                    os._exit(17)
            if f["kind"] in ("hang", "slow"):
                if "entered" in f:
                    Path(f["entered"]).write_text("sleeping")
                time.sleep(float(f["seconds"]))
        nan_rows = {i for i, f in marks.items() if f["kind"] == "nan"}
        if not nan_rows or consume is None:
            return super().simulate(targets, walk_start, n_workers, consume)

        def poisoned(i: int, tr: Any) -> Any:
            if i in nan_rows:
                tr.joint_force = np.full_like(tr.joint_force, np.nan)
                tr.com = np.full_like(tr.com, np.nan)
            return consume(i, tr)

        return super().simulate(targets, walk_start, n_workers, poisoned)


def tiny_problem(engine: str = "mujoco", max_walk_s: float = 1.0) -> ProblemConfig:
    """Quadruped trot on flat ground with a short walking window (cheap; the whole-cycle constraint is off)."""
    return ProblemConfig(robot="quadruped", engine=engine, gait={"pattern": "trot"},  # type: ignore[arg-type]
                         sim=SimSettings(max_walk_s=max_walk_s), objectives={"min_cycles": 0.0})  # type: ignore[arg-type]


def tiny_config(engine: str = "mujoco", **kw: Any) -> OptimizeConfig:
    """pop 12, 2 generations, 10 reference directions (3 partitions)."""
    base: dict[str, Any] = {"pop_size": 12, "generations": 2, "partitions": 3, "seed": 7, "runner": "serial"}
    base.update(kw)
    return OptimizeConfig(problem=tiny_problem(engine), **base)


def crc_of(problem: ProblemConfig, x: np.ndarray) -> str:
    """The CRC FaultyBackend sees for decision vector x."""
    return target_crc(Evaluator(problem).plan(np.asarray(x, float)).q_target)


def comparable(df: pd.DataFrame, drop: Sequence[str] = ("wall_s",)) -> pd.DataFrame:
    """An evaluation table without the columns that legitimately differ between runners (timings)."""
    return df.drop(columns=list(drop)).reset_index(drop=True)
