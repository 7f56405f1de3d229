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


@pytest.fixture(scope="session")
def dask_scheduler():
    """The address of one local Dask cluster (2 worker processes, 1 thread each) for the tests that run on Dask.

    The same cluster as `--dask-local 2` starts (tests/test_optimize_faults.py starts that one itself: it kills a
    worker), shared so that its start-up (two interpreters importing the stack) is paid once per session.
    """
    import logging

    import dask  # deferred: only the Dask tests need it
    from distributed import LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.CRITICAL)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()
