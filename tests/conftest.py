"""Shared fixtures: short simulations so the suite stays fast on 2 cores."""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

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


class _Dask:
    """The shared local Dask cluster: started by the first test that asks for it, closed after the last one.

    Idle, a cluster costs CPU (its scheduler and two workers: about 4 s a minute on 2 cores), so it lives only
    from the first to the last test that uses it (in collection order; under pytest-xdist a worker that never runs
    the last one closes its cluster when the session ends).
    """

    cluster: Any = None
    last: str | None = None


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    users = [it.nodeid for it in items if "dask_scheduler" in getattr(it, "fixturenames", ())]
    _Dask.last = users[-1] if users else None


def pytest_sessionfinish() -> None:
    _close_dask()


def _close_dask() -> None:
    if _Dask.cluster is not None:
        cluster, _Dask.cluster = _Dask.cluster, None
        cluster.close()


@pytest.fixture
def dask_scheduler(request: pytest.FixtureRequest) -> Iterator[str]:
    """The address of one local Dask cluster (2 worker processes, 1 thread each) for the tests that run on Dask.

    The same cluster as `--dask-local 2` starts (tests/test_optimize_faults.py starts that one itself: it kills a
    worker), shared so that its start-up (two interpreters importing the stack) is paid once.
    """
    import logging

    import dask  # deferred: only the Dask tests need it
    from distributed import LocalCluster

    if _Dask.cluster is None:
        with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
            _Dask.cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                         silence_logs=logging.CRITICAL)
    yield _Dask.cluster.scheduler_address
    if request.node.nodeid == _Dask.last:
        _close_dask()
