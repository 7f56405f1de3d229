"""Robustness of a run's gaits as the report shows it: per-solution world statistics and "nominal vs robust".

The numbers come from the run store's robustness study (`modgait robustness`) or, in a robust run
(`optimize --robust-samples K`), from each record's own K worlds (metrics_json["robust"]).
"""

from __future__ import annotations

import html
import json
from typing import Any

import pandas as pd

from modgait.objectives.table import OBJECTIVES
from modgait.problem.robustness import summary
from modgait.store.runstore import RunStore


def robust_data(store: RunStore, pareto: pd.DataFrame) -> dict[int, dict[str, Any]]:
    """Per Pareto solution (by eval_id): success/fall/torque-violation rates, objective spreads and each world's
    values, from the robustness study when there is one, else from a robust run's own worlds."""
    out: dict[int, dict[str, Any]] = {}
    study = store.robustness()
    worlds = store.robustness_samples()
    by_id = {int(r["eval_id"]): r for _, r in study.iterrows()}
    for _, row in pareto.iterrows():
        eid = int(row["eval_id"])
        if eid in by_id:
            r = by_id[eid]
            w = worlds[worlds["eval_id"] == eid]
            out[eid] = {"source": "robustness study", "samples": int(r["samples"]),
                        "success_rate": float(r["success_rate"]), "fall_rate": float(r["fall_rate"]),
                        "torque_violation_rate": float(r["torque_violation_rate"]),
                        **{o: {s: _num(r[f"{o}_{s}"]) for s in ("mean", "p05", "p95")} for o in OBJECTIVES},
                        "nominal": json.loads(str(r["nominal_json"])),
                        "worlds": {"seed": [int(v) for v in w["world_seed"]],
                                   "ok": [s == "ok" for s in w["status"]],
                                   "success": [bool(v) for v in w["success"]],
                                   **{o: [float(v) for v in w[o]] for o in OBJECTIVES}}}
            continue
        rb = _record_robust(row)
        if rb is not None:
            out[eid] = {"source": "optimisation worlds", "samples": int(rb["samples"]),
                        "success_rate": float(rb["success_rate"]), "fall_rate": float(rb["fall_rate"]),
                        "torque_violation_rate": float(rb["torque_violation_rate"]),
                        **{o: summary(rb[o]) for o in OBJECTIVES}, "nominal": None,
                        "worlds": {"seed": list(rb.get("world_seeds", [])), **{o: list(rb[o]) for o in OBJECTIVES}}}
    return out


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if f == f else None


def _record_robust(row: pd.Series) -> dict[str, Any] | None:
    """A robust record's per-world block (None for a nominal record)."""
    try:
        rb = json.loads(str(row.get("metrics_json", "{}"))).get("robust")
    except ValueError:
        return None
    return rb if isinstance(rb, dict) and all(o in rb for o in OBJECTIVES) else None


def nominal_vs_robust(knee: pd.Series | None, robust: dict[int, dict[str, Any]], robust_run: bool) -> str:
    """HTML: the knee point's objectives on the nominal model beside their spread over the sampled worlds."""
    if knee is None or not robust:
        return ""
    eid = int(knee["eval_id"])
    rb = robust.get(eid)
    if rb is None:
        return (f"<p class=\"muted\">The knee point (eval {eid}) has no robustness results: study it with "
                f"<code>modgait robustness RUN --solutions {eid}</code>.</p>")
    nom = rb.get("nominal")
    if nom is None and not robust_run:
        nom = {o: float(knee[o]) for o in OBJECTIVES} | {"success": bool(knee["success"]),
                                                         "torque_violation": float(knee["torque_violation"])}

    def cell(v: Any) -> str:
        if isinstance(v, bool):
            return "yes" if v else "no"
        return "n/a" if v is None else f"{float(v):.4g}"

    rows = []
    for o in OBJECTIVES:
        d = rb[o]
        rows.append(f"<tr><th>{o}</th><td>{cell(nom.get(o) if nom else None)}</td><td>{cell(d['mean'])}</td>"
                    f"<td>{cell(d['p05'])}</td><td>{cell(d['p95'])}</td></tr>")
    rows.append(f"<tr><th>success</th><td>{cell(nom.get('success') if nom else None)}</td>"
                f"<td colspan=\"3\">{100 * rb['success_rate']:.0f} % of worlds (falls in "
                f"{100 * rb['fall_rate']:.0f} %)</td></tr>")
    tv = nom.get("torque_violation") if nom else None
    rows.append(f"<tr><th>torque over the limit</th><td>{cell(None if tv is None else tv > 0)}</td>"
                f"<td colspan=\"3\">{100 * rb['torque_violation_rate']:.0f} % of worlds</td></tr>")
    src = html.escape(rb["source"])
    note = "" if nom is not None else (" The stored objectives of a robust run are statistics over its worlds; run "
                                       "<code>modgait robustness RUN</code> for the nominal values.")
    return (f"<h4>Knee point (eval {eid}): nominal vs robust ({rb['samples']} worlds, {src})</h4>"
            "<table class=\"cmp\" id=\"nominal-vs-robust\"><tr><th></th><th>nominal</th><th>mean over worlds</th>"
            "<th>5th percentile</th><th>95th percentile</th></tr>" + "".join(rows) + "</table>"
            "<p class=\"muted\">The front's colour and marker size are each solution's success rate over the "
            f"sampled worlds; selecting a solution shows its objectives' distribution over the worlds.{note}</p>")
