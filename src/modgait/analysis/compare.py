"""Proposed (speed, stability, load) vs comparative (speed, stability) method: statistics over the Pareto sets.

Each method's Pareto set is summarised by the mean, the sample standard deviation, the minimum and the
maximum of: peak total load (p99 of sum_j |F_j| / W), the largest connector force (p99, N), the mean load
f_load, stability, speed and swing height H. The representative solution of each method is its knee point
(``pareto.knee_index`` over that method's own objectives: closest to the ideal point after min-max
normalisation of the Pareto set). % change = 100 * (proposed - comparative) / |comparative|.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from modgait.analysis import paper
from modgait.analysis.pareto import knee_index
from modgait.core.errors import UserError
from modgait.core.jsonsafe import json_safe

PROPOSED_OBJECTIVES: tuple[str, ...] = ("speed", "stability", "load")
COMPARATIVE_OBJECTIVES: tuple[str, ...] = ("speed", "stability")

# (column, label, json key of the % change of the Pareto-set means)
METRICS: tuple[tuple[str, str, str], ...] = (
    ("peak_load", "max joint load: peak sum|F|/W (p99)", "peak_load_change_pct"),
    ("max_connector_force_n", "max connector force p99 (N)", "connector_force_change_pct"),
    ("load", "mean load f_load (x W)", "load_change_pct"),
    ("stability", "stability f_stability", "stability_change_pct"),
    ("speed", "speed f_speed", "speed_change_pct"),
    ("H", "swing height H (m)", "swing_height_change_pct"),
)
SHORT = {"peak_load": "max load (peak, xW)", "max_connector_force_n": "max connector F (N)",
         "load": "mean load (xW)", "stability": "stability", "speed": "speed", "H": "swing height H (m)"}
KNEE_RULE = ("knee point: the Pareto solution closest to the ideal point after min-max normalisation of the "
             "method's own objectives over its Pareto set")


def pct_change(new: float, old: float) -> float:
    """100 * (new - old) / |old| (NaN when old is 0 or either is not finite)."""
    if not (np.isfinite(new) and np.isfinite(old)) or old == 0:
        return float("nan")
    return float(100.0 * (new - old) / abs(old))


def spread(values: pd.Series) -> dict[str, float]:
    """Mean, sample standard deviation, minimum, median and maximum (NaN-safe)."""
    v = pd.to_numeric(values, errors="coerce").dropna().to_numpy(float)
    if v.size == 0:
        return {"mean": np.nan, "std": np.nan, "min": np.nan, "median": np.nan, "max": np.nan}
    return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0, "min": float(v.min()),
            "median": float(np.median(v)), "max": float(v.max())}


@dataclass
class CompareResult:
    """Statistics of the two Pareto sets, the knee solutions and the % changes."""

    rows: list[dict[str, Any]]
    changes: dict[str, float]
    knee_changes: dict[str, float]
    proposed_knee: dict[str, Any]
    comparative_knee: dict[str, Any]
    n_proposed: int
    n_comparative: int
    meta: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (the --json output)."""
        out: dict[str, Any] = {k: json_safe(v) for k, v in self.changes.items()}
        out.update({
            "knee_changes": {k: json_safe(v) for k, v in self.knee_changes.items()},
            "n_pareto": {"proposed": self.n_proposed, "comparative": self.n_comparative},
            "metrics": [{k: json_safe(v) for k, v in r.items()} for r in self.rows],
            "proposed_knee": {k: json_safe(v) for k, v in self.proposed_knee.items()},
            "comparative_knee": {k: json_safe(v) for k, v in self.comparative_knee.items()},
            "knee_rule": KNEE_RULE,
            "paper": dict(paper.COMPARE_PCT),
        })
        out.update(self.meta)
        return out


def _knee_row(df: pd.DataFrame, objectives: Sequence[str]) -> dict[str, Any]:
    row = df.iloc[knee_index(df, objectives)]
    keep = ["eval_id"] + [m for m, _, _ in METRICS] + ["success", "beta"]
    return {k: (row[k].item() if hasattr(row[k], "item") else row[k]) for k in keep if k in row.index}


def compare_fronts(proposed: pd.DataFrame, comparative: pd.DataFrame,
                   proposed_objectives: Sequence[str] = PROPOSED_OBJECTIVES,
                   comparative_objectives: Sequence[str] = COMPARATIVE_OBJECTIVES) -> CompareResult:
    """Compare two Pareto sets (DataFrames with the run store's columns)."""
    for name, d in (("proposed", proposed), ("comparative", comparative)):
        if d.empty:
            raise UserError(f"compare: the {name} run's Pareto set is empty (no feasible solution)")
    pk, ck = _knee_row(proposed, proposed_objectives), _knee_row(comparative, comparative_objectives)
    rows: list[dict[str, Any]] = []
    changes: dict[str, float] = {}
    knee_changes: dict[str, float] = {}
    for col, label, key in METRICS:
        sp, sc = spread(proposed[col]), spread(comparative[col])
        ch = pct_change(sp["mean"], sc["mean"])
        kch = pct_change(float(pk.get(col, np.nan)), float(ck.get(col, np.nan)))
        changes[key] = ch
        knee_changes[key] = kch
        rows.append({"metric": col, "label": label, "short": SHORT[col], **{f"proposed_{k}": v for k, v in sp.items()},
                     **{f"comparative_{k}": v for k, v in sc.items()}, "change_pct": ch,
                     "proposed_knee": pk.get(col), "comparative_knee": ck.get(col), "knee_change_pct": kch})
    return CompareResult(rows, changes, knee_changes, pk, ck, len(proposed), len(comparative))


def markdown_table(res: CompareResult) -> str:
    """The comparison as a Markdown table (mean ± sd [min, max] over each Pareto set, knee values, % change)."""
    lines = [
        f"| metric | proposed (n={res.n_proposed}) | comparative (n={res.n_comparative}) | change | "
        "proposed knee | comparative knee | knee change |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in res.rows:
        lines.append(
            f"| {r['label']} | {_ms(r, 'proposed')} | {_ms(r, 'comparative')} | {_pct(r['change_pct'])} | "
            f"{_num(r['proposed_knee'])} | {_num(r['comparative_knee'])} | {_pct(r['knee_change_pct'])} |")
    lines.append("")
    lines.append(f"Representative solution: {KNEE_RULE} (proposed eval {res.proposed_knee.get('eval_id')}, "
                 f"comparative eval {res.comparative_knee.get('eval_id')}).")
    lines.append("")
    lines.append("Paper (their PyBullet hexapod): max joint load "
                 f"{paper.COMPARE_PCT['peak_load_change_pct']:+.1f} %, stability "
                 f"{paper.COMPARE_PCT['stability_change_pct']:+.1f} %, speed "
                 f"{paper.COMPARE_PCT['speed_change_pct']:+.1f} %; {paper.COMPARE_NOTE}.")
    return "\n".join(lines) + "\n"


def _ms(r: dict[str, Any], who: str) -> str:
    return (f"{_num(r[f'{who}_mean'])} ± {_num(r[f'{who}_std'])} "
            f"[{_num(r[f'{who}_min'])}, {_num(r[f'{who}_max'])}]")


def _num(v: Any) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "n/a"
    return f"{float(v):.4g}"


def _pct(v: Any) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "n/a"
    return f"{float(v):+.1f} %"
