"""Write engine model files (MJCF / URDF) of a problem's robot and terrain."""

from __future__ import annotations

from pathlib import Path

from modgait.core.atomic import atomic_write_text
from modgait.core.errors import UserError
from modgait.core.outputs import check_output_file
from modgait.problem.config import ProblemConfig
from modgait.robot.assembly import build_robot
from modgait.sim.mjcf import to_mjcf
from modgait.sim.urdf import to_urdf


def export_model_file(cfg: ProblemConfig, fmt: str, out: Path) -> Path:
    """Write the MJCF (`mjcf`) or URDF (`urdf`) of the robot to `out`."""
    check_output_file(out, "-o")
    robot = build_robot(cfg.robot)
    if fmt == "mjcf":
        text = to_mjcf(robot, cfg.terrain, cfg.sim.dt, cfg.sim.substeps, cfg.sim.contact)
    elif fmt == "urdf":
        text = to_urdf(robot)
    else:
        raise UserError(f"--format: unknown format '{fmt}'; use mjcf or urdf")
    atomic_write_text(out, text)
    return out
