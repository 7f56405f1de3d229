"""The run-folder policy: a folder is absent, holds an unfinished run or a finished one, of these settings or not."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from modgait.core.errors import UserError
from modgait.problem.optimize_config import OptimizeConfig
from modgait.store.runstore import RunStore, run_file

FolderState = Literal["absent", "running", "complete"]


def folder_state(run_dir: Path) -> FolderState:
    """absent (no store yet) | running (interrupted, resumable) | complete."""
    run_dir = Path(run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise UserError(f"--out: {run_dir} is a file; give a folder for the run")
    if not run_file(run_dir).is_file():
        return "absent"
    with RunStore(run_dir) as st:
        return "complete" if st.is_complete() else "running"


def check_same(cfg: OptimizeConfig, run_dir: Path) -> None:
    """Refuse a run folder made with other result-deciding settings (problem, budget, seed, ...)."""
    with RunStore(run_dir) as st:
        old = st.optimize_config().result_key()
        st.check_robot()  # the same settings on an edited robot are another run
    new = cfg.result_key()
    diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    if diff:
        raise UserError(f"--out: {run_dir} already holds another run (other settings: {', '.join(diff)} differ); "
                        f"use the same options, choose another --out, or continue that run with "
                        f"`modgait resume {run_dir}`")


def plan_folder(cfg: OptimizeConfig, run_dir: Path) -> FolderState:
    """The state of run_dir for an optimisation of cfg; a run of other settings in it is an error."""
    state = folder_state(run_dir)
    if state != "absent":
        check_same(cfg, run_dir)
    return state
