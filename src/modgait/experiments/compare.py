"""The comparison experiment: the proposed (load-aware) and the comparative (speed, stability) method, same budget."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from modgait.analysis.compare import (
    COMPARATIVE_OBJECTIVES,
    PROPOSED_OBJECTIVES,
    CompareResult,
    compare_fronts,
    markdown_table,
)
from modgait.analysis.figures import comparison_figure
from modgait.analysis.runs import load_run
from modgait.core.atomic import atomic_write_text
from modgait.core.outputs import check_output_folder
from modgait.experiments.runs import ensure_run
from modgait.problem.optimize_config import OptimizeConfig, fit_partitions


def method_config(base: OptimizeConfig, objectives: Sequence[str]) -> OptimizeConfig:
    """The base OptimizeConfig with other objectives; partitions: the paper's 91 points, or fewer for a small pop."""
    data = base.model_dump()
    data["objectives"] = tuple(objectives)
    data["partitions"] = fit_partitions(len(objectives), int(base.pop_size))
    data.pop("hv_ref", None)
    return OptimizeConfig.model_validate(data)


def run_compare(base: OptimizeConfig, out: Path, progress: bool = True) -> tuple[CompareResult, dict[str, Any]]:
    """Run (or reuse / resume) both methods in out/proposed and out/comparative, compare, write the artefacts.

    Writes out/compare.json (the --json numbers), out/compare.md (the table) and out/compare.png / .pdf.
    """
    out = check_output_folder(Path(out), "--out")
    actions = {}
    runs = {}
    configs = {name: method_config(base, objs)  # both validated before either run starts
               for name, objs in (("proposed", PROPOSED_OBJECTIVES), ("comparative", COMPARATIVE_OBJECTIVES))}
    for name, cfg in configs.items():
        actions[name] = ensure_run(cfg, out / name, progress=progress)
        runs[name] = load_run(out / name)
    prop, comp = runs["proposed"], runs["comparative"]
    res = compare_fronts(prop.pareto, comp.pareto, prop.objectives, comp.objectives)
    p = prop.problem
    res.meta = {
        "robot": p.robot, "gait": p.gait.pattern, "terrain": p.terrain.label(), "engine": p.engine,
        "pop_size": base.pop_size, "generations": base.generations, "seed": base.seed,
        "n_evaluations": {"proposed": prop.n_evaluations, "comparative": comp.n_evaluations},
        "runs": {"proposed": str(prop.run_dir), "comparative": str(comp.run_dir)}, "actions": actions,
    }
    d = res.to_dict()
    atomic_write_text(out / "compare.json", json.dumps(d, indent=2))
    title = (f"{Path(p.robot).stem} {p.gait.pattern} {p.terrain.label()}: proposed (speed, stability, load) vs "
             f"comparative (speed, stability), pop {base.pop_size} x {base.generations} gen, seed {base.seed}")
    atomic_write_text(out / "compare.md", f"# {title}\n\n" + markdown_table(res))
    figs = comparison_figure(prop.pareto, comp.pareto, res, out / "compare", title=title)
    d["files"] = [str(out / "compare.json"), str(out / "compare.md")] + [str(f) for f in figs]
    return res, d
