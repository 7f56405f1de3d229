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


@pytest.fixture(scope="session")
def firmware_bin():
    """The firmware's host build folder (leg-sim, fw-codec), brought up to date once per session."""
    from tests.firmware_build import build_firmware  # deferred: only the firmware tests need cmake

    return build_firmware()
