"""MuJoCo's warning text goes to Python logging: no MUJOCO_LOG.TXT in the user's folder, nothing on stdout."""

from __future__ import annotations

import logging

import mujoco

log = logging.getLogger("modgait.sim.mujoco")


def _warning(message: str) -> None:
    # Debug level: the per-evaluation warning counts are already recorded in each Trace (and the run store).
    log.debug("mujoco warning: %s", message)


def route_mujoco_warnings() -> None:
    """Install the handler (MuJoCo's default writes MUJOCO_LOG.TXT into the working directory and prints)."""
    mujoco.set_mju_user_warning(_warning)

