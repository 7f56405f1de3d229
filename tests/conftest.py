"""Shared fixtures: short simulations so the suite stays fast on 2 cores."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from modgait.problem.config import ProblemConfig  # noqa: E402
from modgait.problem.evaluator import Evaluator  # noqa: E402


def problem(robot: str = "hexapod", gait: str = "tripod", **kw: object) -> ProblemConfig:
    """A ProblemConfig with optional nested overrides (terrain=..., sim=..., objectives=...)."""
    data: dict[str, object] = {"robot": robot, "gait": {"pattern": gait}}
    data.update(kw)
    return ProblemConfig.model_validate(data)


@pytest.fixture(scope="session")
def hexapod_flat() -> Evaluator:
    return Evaluator(problem())


@pytest.fixture(scope="session")
def quadruped_flat() -> Evaluator:
    return Evaluator(problem("quadruped", "trot"))
