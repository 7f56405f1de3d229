"""Acceptance of a MuJoCo contact model against the reference model (sim.contact), per docs/engines.md.

Standing statics (hexapod, quadruped), a standing robot on 10° and 15° slopes (mu 0.8), and N random gaits per
preset (quadruped trot, hexapod tripod, hexapod tetrapod) with the default simulation settings, each evaluated
with both models. Usage: python benchmarks/contact_accuracy.py [--contact fast] [--n 100] [--seed 7] [--json]

A candidate that is not one of sim.mjcf.CONTACT_MODELS is measured as "fast" with fields replaced:
    python benchmarks/contact_accuracy.py --set cone=pyramidal,impratio=1
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from typing import Any

import numpy as np
from scipy.stats import spearmanr

from modgait.problem.config import ProblemConfig
from modgait.problem.evaluator import Evaluator
from modgait.sim import mjcf

PRESETS = (("quadruped", "trot"), ("hexapod", "tripod"), ("hexapod", "tetrapod"))
# acceptance thresholds of a contact model, checked here and (on fewer, shorter gaits) in tests/test_contact_model.py
MIN_SPEED_RHO = 0.98
MAX_STABILITY_DIFF = 0.02  # mean |difference|
MAX_LOAD_DIFF = 0.02  # mean |relative difference|
MIN_VERDICT_AGREEMENT = 0.95  # fell and success
MAX_STATICS_DIFF = 0.01
MAX_SLIDE_M = 0.002  # 10 degree slope, 5 s


def problem(robot: str, gait: str, contact: str, **kw: Any) -> ProblemConfig:
    """A preset problem with the given contact model and nested overrides (terrain=..., sim=...)."""
    data: dict[str, Any] = {"robot": robot, "gait": {"pattern": gait}, **kw}
    data["sim"] = {**data.get("sim", {}), "contact": contact}
    return ProblemConfig.model_validate(data)


def statics(robot: str, gait: str, contact: str, seconds: float = 2.0) -> dict[str, float]:
    """A standing trial: stability, load, the legs' vertical force on the base and the feet's normal force (N)."""
    ev = Evaluator(problem(robot, gait, contact))
    e = ev.stand(seconds)
    tr = e.trace
    assert tr is not None
    w = tr.window()
    first = [leg.joint_ids[0] for leg in ev.robot.legs]
    return {"stability": e.metrics.stability, "load": e.metrics.load,
            "first_joint_fz_n": float(np.abs(tr.joint_force_world()[w][:, first, 2].sum(axis=1)).mean()),
            "foot_fz_n": float(np.abs(tr.foot_force[w][:, :, 2].sum(axis=1)).mean())}


def slope_slide(contact: str, slope_deg: float, seconds: float = 5.0, robot: str = "hexapod",
                gait: str = "tripod") -> dict[str, float | bool]:
    """Standing on a slope (mu 0.8): the largest horizontal foot displacement over `seconds` and the verdicts."""
    ev = Evaluator(problem(robot, gait, contact, terrain={"kind": "slope", "slope_deg": slope_deg, "friction": 0.8}))
    e = ev.stand(seconds)
    tr = e.trace
    assert tr is not None
    slide = float(np.abs(tr.foot_pos[-1, :, :2] - tr.foot_pos[tr.walk_start, :, :2]).max())
    base = float(tr.base_pos[-1, 0] - tr.base_pos[tr.walk_start, 0])
    return {"foot_slide_m": slide, "base_dx_m": base, "fell": e.metrics.fell}


def random_gaits(robot: str, gait: str, contacts: tuple[str, str], n: int, seed: int, workers: int = 2,
                 **kw: Any) -> dict[str, Any]:
    """n uniformly random gaits evaluated with both contact models: {contact: {metric: array}} and timings."""
    out: dict[str, Any] = {}
    xs = None
    for contact in contacts:
        ev = Evaluator(problem(robot, gait, contact, **kw))
        if xs is None:
            rng = np.random.default_rng(seed)
            xs = ev.lower + rng.random((n, ev.n_var)) * (ev.upper - ev.lower)
        t0 = time.perf_counter()
        res = ev.evaluate(xs, n_workers=workers)
        m = {k: np.array([getattr(r.metrics, k) for r in res], dtype=float)
             for k in ("speed", "stability", "load", "peak_load", "max_torque_nm")}
        m.update(fell=np.array([r.metrics.fell for r in res]), success=np.array([r.metrics.success for r in res]),
                 ok=np.array([r.metrics.status == "ok" for r in res]))
        out[contact] = m
        out[contact + "_wall_s"] = time.perf_counter() - t0
    return out


def compare(pair: dict[str, Any], contacts: tuple[str, str]) -> dict[str, float]:
    """Agreement of the candidate (contacts[0]) with the reference (contacts[1]) on the gaits both simulated."""
    a, b = pair[contacts[1]], pair[contacts[0]]
    ok = a["ok"] & b["ok"]
    rel = np.abs(b["load"][ok] / a["load"][ok] - 1)
    return {"n_ok": int(ok.sum()), "speed_rho": float(spearmanr(a["speed"][ok], b["speed"][ok]).statistic),
            "speed_mean_abs_diff": float(np.abs(a["speed"] - b["speed"])[ok].mean()),
            "stability_mean_abs_diff": float(np.abs(a["stability"] - b["stability"])[ok].mean()),
            "stability_max_abs_diff": float(np.abs(a["stability"] - b["stability"])[ok].max()),
            "load_mean_abs_rel_diff": float(rel.mean()), "load_max_abs_rel_diff": float(rel.max()),
            "peak_load_mean_abs_rel_diff": float(np.abs(b["peak_load"][ok] / a["peak_load"][ok] - 1).mean()),
            "max_torque_mean_abs_rel_diff": float(np.abs(b["max_torque_nm"][ok] / a["max_torque_nm"][ok] - 1).mean()),
            "fell_agreement": float(np.mean(a["fell"][ok] == b["fell"][ok])),
            "success_agreement": float(np.mean(a["success"][ok] == b["success"][ok])),
            "fell_reference": int(a["fell"][ok].sum()), "fell_candidate": int(b["fell"][ok].sum()),
            "status_agreement": float(np.mean(a["ok"] == b["ok"]))}


def passes(row: dict[str, float]) -> bool:
    """Whether a random-gait comparison meets the acceptance thresholds."""
    return (row["speed_rho"] >= MIN_SPEED_RHO and row["stability_mean_abs_diff"] <= MAX_STABILITY_DIFF
            and row["load_mean_abs_rel_diff"] <= MAX_LOAD_DIFF and row["fell_agreement"] >= MIN_VERDICT_AGREEMENT
            and row["success_agreement"] >= MIN_VERDICT_AGREEMENT)


def set_candidate(spec: str) -> mjcf.ContactModel:
    """Replace the "fast" contact model in this process by its fields changed as `spec` says (k=v,k=v)."""
    base = mjcf.CONTACT_MODELS["fast"]
    kinds = {f.name: type(getattr(base, f.name)) for f in dataclasses.fields(base)}
    changes: dict[str, Any] = {}
    for item in filter(None, spec.split(",")):
        k, _, v = item.partition("=")
        changes[k] = v.lower() in ("1", "true", "yes") if kinds[k] is bool else kinds[k](v)
    mjcf.CONTACT_MODELS["fast"] = dataclasses.replace(base, **changes)
    return mjcf.CONTACT_MODELS["fast"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--contact", default="fast", help="the candidate contact model")
    ap.add_argument("--n", type=int, default=100, help="random gaits per preset")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--set", default="", help="candidate: the fast model with fields replaced, e.g. cone=pyramidal")
    a = ap.parse_args()
    contacts = (a.contact, "reference")
    report: dict[str, Any] = {"contact": a.contact, "n": a.n, "seed": a.seed}
    if a.set:
        report["candidate"] = dataclasses.asdict(set_candidate(a.set))
        contacts = ("fast", "reference")
    cand = contacts[0]
    report["statics"] = {}
    for robot, gait in PRESETS[:2]:
        s = {c: statics(robot, gait, c) for c in contacts}
        diff = max(abs(s[cand][k] / s["reference"][k] - 1) for k in s[cand])
        report["statics"][robot] = {"candidate": s[cand], "reference": s["reference"], "max_rel_diff": diff}
    report["slope"] = {f"{deg:g}": {c: slope_slide(c, deg) for c in contacts} for deg in (10.0, 15.0)}
    report["gaits"] = {}
    for robot, gait in PRESETS:
        pair = random_gaits(robot, gait, contacts, a.n, a.seed, a.workers)
        row = compare(pair, contacts)
        row.update(candidate_wall_s=pair[cand + "_wall_s"], reference_wall_s=pair["reference_wall_s"],
                   passes=passes(row))
        report["gaits"][f"{robot} {gait}"] = row
    if a.json:
        print(json.dumps(report, indent=1))
        return
    print(f"contact model '{a.contact}'{' with ' + a.set if a.set else ''} vs 'reference'")
    for robot, s in report["statics"].items():
        print(f"standing {robot}: " + ", ".join(f"{k} {s['candidate'][k]:.4f} / {s['reference'][k]:.4f}"
                                                 for k in s["candidate"]) + f"; max rel diff {s['max_rel_diff']:.3%}")
    for deg, s in report["slope"].items():
        print(f"slope {deg} deg, 5 s: " + ", ".join(
            f"{c} foot slide {v['foot_slide_m'] * 1e3:.2f} mm (base {v['base_dx_m'] * 1e3:+.2f} mm, fell {v['fell']})"
            for c, v in s.items()))
    print(f"\n{a.n} random gaits per preset (seed {a.seed}), default simulation settings:")
    print("| preset | speed ρ | stability mean / max abs diff | load mean / max abs diff | peak load | max torque |"
          " fell agree | success agree | fell (ref / cand) | wall s (cand / ref) | passes |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in report["gaits"].items():
        print(f"| {name} | {r['speed_rho']:.4f} | {r['stability_mean_abs_diff']:.4f} / "
              f"{r['stability_max_abs_diff']:.4f} | {r['load_mean_abs_rel_diff']:.2%} / "
              f"{r['load_max_abs_rel_diff']:.2%} | "
              f"{r['peak_load_mean_abs_rel_diff']:.2%} | {r['max_torque_mean_abs_rel_diff']:.2%} | "
              f"{r['fell_agreement']:.0%} | {r['success_agreement']:.0%} | {r['fell_reference']} / "
              f"{r['fell_candidate']} | {r['candidate_wall_s']:.1f} / {r['reference_wall_s']:.1f} | {r['passes']} |")


if __name__ == "__main__":
    main()
