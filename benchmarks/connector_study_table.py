"""The tables of the connector study (docs/connectors.md) from one scripts/connector_study.sh folder.

    .venv/bin/python benchmarks/connector_study_table.py runs/connectors

Per run (cell, objective set, seed): the Pareto set's size, its largest and mean connector utilisation, the share
of its gaits that would open a lock (u > 1), its best and mean speed and mean stability, and the cost against the
speed-only arm of the same cell and seed (% change of the Pareto-set mean speed and stability); then per cell and
objective set the means over the seeds found, with the lock-safe part of each front (u ≤ 1: what a user who needs
the locks closed can pick from): its size per seed and its best speed and stability, averaged over the seeds that
have one. Runs not finished are listed as such.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path
from typing import Any

from modgait.store.runstore import RunStore

CELLS = ("tetrapod-flat", "tripod-step")
ARMS = ("speed", "load", "detach")
SEEDS = (1, 2, 3)
LABEL = {"speed": "speed,stability (speed-only)", "load": "speed,stability,load (paper)",
         "detach": "speed,stability,detach_risk"}


def run_row(run_dir: Path) -> dict[str, Any] | None:
    """One finished run's numbers, or None when it is missing or unfinished."""
    if not (run_dir / "run.sqlite").is_file():
        return None
    with RunStore(run_dir) as st:
        if not st.is_complete():
            return None
        p = st.pareto()
        n_eval = st.n_evaluations()
    if p.empty:
        return {"n": 0, "n_eval": n_eval}
    u = p["connector_utilisation"].astype(float)
    safe = p[u <= 1.0]
    return {"n": len(p), "n_eval": n_eval, "u_max": float(u.max()), "u_mean": float(u.mean()), "u_min": float(u.min()),
            "safe_n": len(safe), "safe_speed_best": float(safe["speed"].max()) if len(safe) else float("nan"),
            "safe_stability_best": float(safe["stability"].max()) if len(safe) else float("nan"),
            "open_share": float((u > 1.0).mean()), "critical": str(p["critical_connector"].iloc[int(u.argmax())]),
            "speed_best": float(p["speed"].max()), "speed_mean": float(p["speed"].mean()),
            "stability_mean": float(p["stability"].mean()), "load_mean": float(p["load"].mean())}


def _pct(a: float | None, b: float | None) -> str:
    if a is None or b is None or b == 0:
        return "n/a"
    return f"{100 * (a / b - 1):+.1f} %"


def tables(out: Path) -> list[str]:
    """The per-run table and the per-cell summary, as markdown lines."""
    rows: dict[tuple[str, str, int], dict[str, Any] | None] = {
        (c, a, s): run_row(out / c / f"{a}-s{s}") for c in CELLS for a in ARMS for s in SEEDS}
    lines = ["| cell | objectives | seed | Pareto gaits | max u (critical) | mean u | share u > 1 | best speed | "
             "mean speed | mean stability | mean load | speed vs speed-only | stability vs speed-only |",
             "|---|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|"]
    for (c, a, s), r in rows.items():
        if r is None:
            lines.append(f"| {c} | {LABEL[a]} | {s} | not run yet | | | | | | | | | |")
            continue
        if not r["n"]:
            lines.append(f"| {c} | {LABEL[a]} | {s} | 0 (no feasible gait) | | | | | | | | | |")
            continue
        ref = rows.get((c, "speed", s))
        ref_speed = ref.get("speed_mean") if ref else None
        ref_stab = ref.get("stability_mean") if ref else None
        lines.append(f"| {c} | {LABEL[a]} | {s} | {r['n']} | {r['u_max']:.3f} ({r['critical']}) | {r['u_mean']:.3f} "
                     f"| {100 * r['open_share']:.0f} % | {r['speed_best']:.3f} | {r['speed_mean']:.3f} | "
                     f"{r['stability_mean']:.3f} | {r['load_mean']:.3f} | {_pct(r['speed_mean'], ref_speed)} | "
                     f"{_pct(r['stability_mean'], ref_stab)} |")
    lines += ["", "| cell | objectives | runs | max u (mean over seeds) | min u | share u > 1 | mean speed | "
              "mean stability | lock-safe gaits (u ≤ 1) | their best speed | their best stability |",
              "|---|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|"]
    for c in CELLS:
        for a in ARMS:
            done = [r for (cc, aa, _), r in rows.items() if cc == c and aa == a and r and r["n"]]
            if not done:
                lines.append(f"| {c} | {LABEL[a]} | 0 | | | | | | | | |")
                continue

            def m(k: str, done: list[dict[str, Any]] = done) -> float:
                return statistics.fmean(r[k] for r in done)

            safe = [r for r in done if r["safe_n"]]

            def ms(k: str, safe: list[dict[str, Any]] = safe) -> str:
                return f"{statistics.fmean(r[k] for r in safe):.3f}" if safe else "none"

            lines.append(f"| {c} | {LABEL[a]} | {len(done)} | {m('u_max'):.3f} | {m('u_min'):.3f} | "
                         f"{100 * m('open_share'):.0f} % | {m('speed_mean'):.3f} | {m('stability_mean'):.3f} | "
                         f"{' / '.join(str(r['safe_n']) for r in done)} | {ms('safe_speed_best')} | "
                         f"{ms('safe_stability_best')} |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path, help="the study folder of scripts/connector_study.sh")
    a = ap.parse_args()
    print("\n".join(tables(a.out)))


if __name__ == "__main__":
    main()
