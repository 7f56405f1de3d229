"""Time-step check of the connector utilisation (docs/connectors.md): 240 Hz vs 960 Hz physics.

Peak joint forces are time-step artefacts (contact spikes shrink as the physics step does); the dwell-filtered
utilisation must not be. N random gaits per preset (quadruped trot, hexapod tripod; uniform within the default
bounds, seeded) are simulated with `sim.substeps` = 1 (240 Hz physics, the default) and 4 (960 Hz; the control rate
and so the Trace's sampling stay 240 Hz), and the peak over the commanded motion is compared for:

- raw: u(t) unfiltered;
- min: the running minimum over the dwell (the model's filter, robot/connector.py);
- mean: a moving mean over the dwell (the alternative the issue names).

The relative change is |u_960 / u_240 - 1|; the target is < 10 % for the model's filter. "standing": the gaits that
fall at neither rate (a gait that falls is infeasible by the fall constraint whatever its connectors; a quadruped
that tips over in its two-leg start-up moves differently at the two rates, docs/connectors.md).
Usage: python benchmarks/connector_timestep.py [--n 20] [--seed 11] [--workers 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from modgait.gait.generator import JointPlan
from modgait.problem.config import ProblemConfig
from modgait.problem.evaluator import Evaluator
from modgait.robot.connector import dwell_filter, dwell_samples, resolve_wrench, utilisation
from modgait.sim.trace import Trace

PRESETS = (("quadruped", "trot"), ("hexapod", "tripod"))
RATES = {240: 1, 960: 4}  # physics rate (Hz) -> sim.substeps at the 240 Hz control rate
TARGET = 0.10


def moving_mean(u: np.ndarray, w: int) -> np.ndarray:
    """Mean of u over the last w samples (0 before w samples exist, as for the model's filter)."""
    c = np.cumsum(np.vstack([np.zeros((1, u.shape[1])), u]), axis=0)
    out = np.zeros_like(u)
    out[w - 1:] = (c[w:] - c[:-w]) / w
    return out


# other filters of the lock's time scale, in samples at 240 Hz (docs/connectors.md): running minima, moving means
CANDIDATES = {**{f"min{w}": ("min", w) for w in (10, 15, 24)}, **{f"mean{w}": ("mean", w) for w in (10, 24, 48)}}


def peaks(ev: Evaluator, plan: JointPlan, tr: Trace) -> dict[str, Any]:
    """Peak raw / running-min / moving-mean utilisation over the commanded motion of one trace."""
    specs = ev.robot.connector_specs()
    u = utilisation(resolve_wrench(tr.joint_force, tr.joint_moment, ev.robot.connector_axes()), specs)
    w = [dwell_samples(s.dwell_s, tr.dt) for s in specs]
    s0 = plan.schedule.n_settle
    m = ev.score_plan(tr, plan)
    f = dwell_filter(u, w)
    # the sample the robot fell at (objectives.metrics.fall's reason ends "at t = X s"): the peak before it is the
    # gait's, after it that of a robot lying on the ground (which a fall moves chaotically: it differs by rate)
    end = int(round(float(m.fell_reason.rsplit("at t = ", 1)[1].split()[0]) / tr.dt)) if m.fell else tr.n_steps
    end = max(end, s0 + 1)
    return {"raw": float(u[s0:].max()), "min": float(f[s0:].max()),
            "mean": float(moving_mean(u, max(w))[s0:].max()), "min_before_fall": float(f[s0:end].max()),
            "metric": m.connector_utilisation, "fell": bool(m.fell), "fall_s": end * tr.dt if m.fell else None,
            "ok": m.status == "ok", "peak_force_n": float(np.linalg.norm(tr.joint_force[s0:], axis=-1).max()),
            **{name: float((dwell_filter(u, [n] * len(w)) if how == "min" else moving_mean(u, n))[s0:].max())
               for name, (how, n) in CANDIDATES.items()}}


def run_preset(robot: str, gait: str, n: int, seed: int, workers: int) -> dict[str, Any]:
    """n random gaits at each physics rate: per rate the peaks of every gait, and the wall time."""
    out: dict[str, Any] = {"robot": robot, "gait": gait}
    xs = None
    for hz, sub in RATES.items():
        ev = Evaluator(ProblemConfig.model_validate({"robot": robot, "gait": {"pattern": gait},
                                                    "sim": {"substeps": sub}}))
        if xs is None:
            rng = np.random.default_rng(seed)
            xs = ev.lower + rng.random((n, ev.n_var)) * (ev.upper - ev.lower)
        t0 = time.perf_counter()
        rows = ev.rollout(xs, workers, lambda _, plan, tr, ev=ev: peaks(ev, plan, tr) if tr.status == "ok" else None)
        out[str(hz)] = rows
        out[f"{hz}_wall_s"] = round(time.perf_counter() - t0, 1)
    return out


def summary(res: dict[str, Any]) -> dict[str, Any]:
    """Per filter the largest and median relative change 240 -> 960 Hz, on every gait and on those that stand."""
    a, b = res["240"], res["960"]
    both = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
    standing = [(x, y) for x, y in both if not x["fell"] and not y["fell"]]
    s: dict[str, Any] = {"n": len(both), "n_standing": len(standing),
                         "fell_differs": sum(x["fell"] != y["fell"] for x, y in both)}
    for key in ("raw", "min", "mean", "min_before_fall", "peak_force_n", *CANDIDATES):
        for name, pairs in (("all", both), ("standing", standing)):
            rel = np.array([abs(y[key] / x[key] - 1) for x, y in pairs]) if pairs else np.array([np.nan])
            s[f"{key}_{name}_max_rel"] = round(float(rel.max()), 4)
            s[f"{key}_{name}_median_rel"] = round(float(np.median(rel)), 4)
    s["metric_is_min"] = all(abs(x["metric"] - x["min"]) < 1e-12 for x, _ in both)
    s["u240_range"] = [round(min(x["min"] for x, _ in both), 3), round(max(x["min"] for x, _ in both), 3)]
    return s


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20, help="random gaits per preset")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    report = {}
    for robot, gait in PRESETS:
        res = run_preset(robot, gait, a.n, a.seed, a.workers)
        report[f"{robot}_{gait}"] = {"summary": summary(res), "wall_s": {k: v for k, v in res.items()
                                                                          if k.endswith("wall_s")}, "gaits": res}
    if a.json:
        print(json.dumps(report))
        return
    for key, r in report.items():
        s = r["summary"]
        print(f"{key}: {s['n']} gaits ({s['n_standing']} stand at both rates, fall verdict differs on "
              f"{s['fell_differs']}); u at 240 Hz in {s['u240_range']}; wall {r['wall_s']}")
        for f in ("raw", "min", "mean", "min_before_fall", "peak_force_n", *CANDIDATES):
            print(f"  {f:15s} max |rel. change| all {100 * s[f + '_all_max_rel']:6.1f} % (median "
                  f"{100 * s[f + '_all_median_rel']:5.1f} %), standing {100 * s[f + '_standing_max_rel']:6.1f} % "
                  f"(median {100 * s[f + '_standing_median_rel']:5.1f} %)")
        verdict = {k: "PASS" if s[f"min_{k}_max_rel"] < TARGET else "FAIL" for k in ("all", "standing")}
        print(f"  the model's filter (running minimum), target < {100 * TARGET:.0f} %: every gait {verdict['all']}, "
              f"gaits that do not fall (those the connector constraint decides) {verdict['standing']}")


if __name__ == "__main__":
    main()
