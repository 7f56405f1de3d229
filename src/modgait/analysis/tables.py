"""Terminal tables (rich) for evaluations and run summaries."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from modgait.analysis.compare import CompareResult
    from modgait.analysis.regression import RegressionResult

_ROWS = [
    ("speed", "f_speed (normalised)"), ("stability", "f_stability"), ("load", "f_load (x W)"),
    ("peak_load", "peak load p99 (x W)"), ("max_torque_nm", "max demanded torque (N m)"),
    ("max_torque_startup_nm", "... during the start-up (N m)"),
    ("torque_violation", "torque constraint g (<= 0 ok)"), ("startup_slip_m", "start-up foot slide (m)"),
    ("stance_slip_m_s", "stance slip (m/s)"), ("leg_contact_share", "shank on terrain (share)"),
    ("distance_x_m", "distance x (m)"),
    ("distance_y_m", "drift y (m)"), ("duration_s", "walking window (s)"), ("max_connector_force_n",
     "max connector force p99 (N)"), ("max_bending_moment_nm", "max bending moment p99 (N m)"),
    ("clamped_targets", "clamped IK targets"), ("fell", "fell"), ("fell_reason", "why"), ("success", "success"),
    ("status", "status"),
]


def print_evaluation(out: Mapping[str, object], console: Console | None = None) -> None:
    """Print one evaluation as a two-column table."""
    console = console or Console()
    t = Table(title=f"{out.get('robot')} · {out.get('gait')} · {out.get('terrain')} · {out.get('engine')}")
    t.add_column("metric")
    t.add_column("value", justify="right")
    for key, label in _ROWS:
        v = out.get(key)
        if v is None or v == "":
            continue
        t.add_row(label, f"{v:.4f}" if isinstance(v, float) else str(v))
    console.print(t)
    if "params" in out:
        console.print("params: " + ", ".join(f"{k}={v:.4g}" for k, v in out["params"].items()))  # type: ignore[attr-defined]


def _fmt(v: object, digits: int = 4) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "n/a" if v != v else f"{v:.{digits}g}"
    return str(v)


def _pct(v: object) -> str:
    if not isinstance(v, int | float) or v != v:
        return "n/a"
    return f"{float(v):+.1f} %"


def print_compare(res: CompareResult, console: Console | None = None) -> None:
    """The proposed vs comparative table (means ± sd over each Pareto set, knee points, % change)."""
    console = console or Console()
    r = res
    t = Table(title=f"Pareto sets, mean ± sd: proposed (n={r.n_proposed}) vs comparative (n={r.n_comparative}); "
                    "knee points")
    for c in ("metric", "proposed", "comparative", "change", "knee prop.", "knee comp.", "knee chg"):
        t.add_column(c, justify="left" if c == "metric" else "right")
    for row in r.rows:
        t.add_row(row["short"], f"{_fmt(row['proposed_mean'])} ± {_fmt(row['proposed_std'], 2)}",
                  f"{_fmt(row['comparative_mean'])} ± {_fmt(row['comparative_std'], 2)}", _pct(row["change_pct"]),
                  _fmt(row["proposed_knee"]), _fmt(row["comparative_knee"]), _pct(row["knee_change_pct"]))
    console.print(t)


def print_regression(res: RegressionResult, console: Console | None = None) -> None:
    """The regression table by the paper's variable groups, the fit statistics and the warnings."""
    console = console or Console()
    r = res
    t = Table(title=f"OLS of {r.target} over the {r.sample} (n = {r.n}, k = {r.k}): R² = {_fmt(r.r2, 3)}, "
                    f"adj. R² = {_fmt(r.adj_r2, 3)}, F-test p = {_fmt(r.f_pvalue, 3)}")
    for c in ("group", "variable", "B", "std. beta", "SE", "t", "p", "VIF", ""):
        t.add_column(c, justify="left" if c in ("group", "variable") else "right")
    last = None
    gp = {g["group"]: g["p"] for g in r.groups.to_dict(orient="records")}
    for row in r.table.to_dict(orient="records"):
        g = row["group"]
        label = f"{g} (group p {_fmt(gp.get(g), 3)})" if g != last else ""
        last = g
        t.add_row(label, row["variable"], _fmt(row["B"]), _fmt(row["beta_std"], 3), _fmt(row["se"], 3),
                  _fmt(row["t"], 3), _fmt(row["p"], 3), _fmt(row["vif"], 3), "*" if row["p"] < 0.05 else "")
    console.print(t)
    console.print(f"intercept {_fmt(r.intercept)}; condition number (standardised) {_fmt(r.condition_number, 3)}; "
                  "* p < 0.05")
    for w in r.warnings:
        console.print(f"[yellow]warning:[/yellow] {w}")


def print_pick(out: Mapping[str, Any], console: Console | None = None) -> None:
    """The chosen solution: its eval_id, the rule, its parameters and metrics."""
    console = console or Console()
    console.print(f"eval_id {out['eval_id']}  ({out['rule']}; {out['problem']}; "
                  f"{'in' if out['in_pareto'] else 'not in'} the Pareto set of {out['n_pareto']})")
    t = Table(show_header=False)
    t.add_column("k")
    t.add_column("v", justify="right")
    for k, v in out["metrics"].items():
        t.add_row(k, _fmt(v))
    console.print(t)
    console.print("params: " + ", ".join(f"{k}={v:.4g}" for k, v in out["params"].items()))
    if "params_file" in out:
        console.print(f"wrote {out['params_file']}")
