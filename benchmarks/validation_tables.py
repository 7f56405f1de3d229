"""Markdown tables of docs/validation.md from one validation study folder (scripts/validation_study.sh OUT).

    .venv/bin/python benchmarks/validation_tables.py runs/v3            # falls a constraint
    .venv/bin/python benchmarks/validation_tables.py runs/v3-allow      # the paper's setup

Prints the success matrix (with the fallen Pareto gaits), the per-cell regressions of load on the gait
parameters and the load-aware vs speed-only comparison over the seeds found; cells not finished are listed as such.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

ORDER = ("4_trot", "6_wave", "6_tetrapod", "6_tripod")
TERRAINS = ("flat", "slope", "step")


def _p(x: float) -> str:
    return f"{x:.2g}" if x >= 1e-3 else f"{x:.0e}"


def matrix_table(out: Path) -> list[str]:
    """The success matrix: one row per cell, the summary line of `modgait matrix --json`."""
    path = out / "matrix.json"
    cells: dict[str, dict[str, Any]] = {}
    if path.exists() and path.stat().st_size:
        cells = {c["cell"]: c for c in json.loads(path.read_text())["cells"]}
    rows = ["| cell | success | successful / Pareto | fell on the front | best speed (m/s) | best stability | "
            "mean load | mean stance slip (m/s) | wall (s) |", "|---|:-:|--:|--:|--:|--:|--:|--:|--:|"]
    for g in ORDER:
        for t in TERRAINS:
            name = f"{g}_{t}"
            c = cells.get(name)
            label = name.replace("_", " ")
            if c is None or c.get("status") != "done":
                rows.append(f"| {label} | not run yet | | | | | | | |")
                continue
            rows.append(
                f"| {label} | {'✓' if c['success'] else '✗'} | {c['n_success']} / {c['n_pareto']} | {c['n_fell']} | "
                f"{c['best_speed']:.3f} ({c['speed_m_s']:.3f}) | {c['best_stability']:.3f} | {c['mean_load']:.3f} | "
                f"{c['mean_stance_slip_m_s']:.4f} | {c['wall_s']:.0f} |")
    return rows


def regression_table(out: Path) -> list[str]:
    """Per-cell OLS of load on the gait parameters (`modgait regress CELL --json`)."""
    rows = ["| cell | n | R² | β: B (β*), p | H: B (β*), p | significant (p < 0.05) | group p: βH / L / V | warnings |",
            "|---|--:|--:|---|---|---|---|---|"]
    for t in TERRAINS:
        for g in ORDER:
            f = out / "matrix" / f"{g}_{t}" / "regression.json"
            label = f"{g}_{t}".replace("_", " ")
            if not f.exists() or not f.stat().st_size:
                rows.append(f"| {label} | not run yet | | | | | | |")
                continue
            r = json.loads(f.read_text())
            co = {c["variable"]: c for c in r["coefficients"]}

            def cell(v: str, co: dict[str, Any] = co) -> str:
                c = co[v]
                s = f"{c['B']:+.3g} ({c['beta_std']:+.2f}), {_p(c['p'])}"
                return f"**{s}**" if c["significant"] else s

            groups = " / ".join(_p(gr["p"]) for gr in r["groups"])
            warn = "n < 5k" if any("small sample" in w for w in r["warnings"]) else ""
            rows.append(f"| {label} | {r['n']} | {r['r2']:.2f} | {cell('beta')} | {cell('H')} | "
                        f"{', '.join(r['significant'])} | {groups} | {warn} |")
    return rows


COMPARE = (("peak_load_change_pct", "max joint load (`peak_load`)"),
           ("connector_force_change_pct", "max connector force (p99)"),
           ("load_change_pct", "mean load f_load"), ("stability_change_pct", "stability"),
           ("speed_change_pct", "speed"), ("swing_height_change_pct", "swing height H"))


def compare_table(out: Path) -> list[str]:
    """Load-aware vs speed-only, % change of the Pareto-set means and of the knee points, per seed."""
    runs = []
    for s in (1, 2, 3):
        f = out / f"compare-s{s}.json"
        if f.exists() and f.stat().st_size:
            runs.append((s, json.loads(f.read_text())))
    if not runs:
        return ["(no comparison finished)"]
    head = " | ".join(f"seed {s}" for s, _ in runs)
    rows = [f"| quantity | {head} | mean (sd) | knee points, mean |", "|---|" + "--:|" * (len(runs) + 2)]
    for key, label in COMPARE:
        vals = [r[key] for _, r in runs]
        knees = [r["knee_changes"][key] for _, r in runs]
        sd = f" ({statistics.stdev(vals):.1f})" if len(vals) > 1 else ""
        rows.append(f"| {label} | " + " | ".join(f"{v:+.1f} %" for v in vals)
                    + f" | **{statistics.mean(vals):+.1f} %**{sd} | "
                    + " / ".join(f"{k:+.1f}" for k in knees) + f", {statistics.mean(knees):+.1f} % |")
    sizes = " | ".join(f"{r['n_pareto']['proposed']} / {r['n_pareto']['comparative']}" for _, r in runs)
    rows.append(f"| Pareto set size (proposed / comparative) | {sizes} | | |")
    return rows


def main() -> None:
    """Print the three tables of one study folder."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    a = ap.parse_args()
    for title, rows in (("Success matrix", matrix_table(a.out)), ("Regressions", regression_table(a.out)),
                        ("Load-aware vs speed-only", compare_table(a.out))):
        print(f"### {title} ({a.out})\n")
        print("\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
