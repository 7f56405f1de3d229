"""Deployment: framed serial protocol to the leg controllers (ports, streamer, deploy session), CyberGear CAN codec.

The trajectory file format lives in modgait.core.trajectory_file; its public names are re-exported here.
"""

from modgait.core.trajectory_file import Limits, Trajectory, load_trajectory, save_trajectory
from modgait.deploy.checks import CheckedTrajectory, Feasibility, check_trajectory, feasibility_from, robot_of
from modgait.deploy.ports import BytePort, FdPort, PortSpec, open_port
from modgait.deploy.session import DeployInterrupted, deploy_trajectory, emergency_stop, plan_legs
from modgait.deploy.streamer import LegPlan, LegStreamer, LinkError
from modgait.deploy.summary import DeploySummary

__all__ = [
    "BytePort",
    "CheckedTrajectory",
    "DeployInterrupted",
    "DeploySummary",
    "FdPort",
    "Feasibility",
    "LegPlan",
    "LegStreamer",
    "Limits",
    "LinkError",
    "PortSpec",
    "Trajectory",
    "check_trajectory",
    "deploy_trajectory",
    "emergency_stop",
    "feasibility_from",
    "load_trajectory",
    "open_port",
    "plan_legs",
    "robot_of",
    "save_trajectory",
]
