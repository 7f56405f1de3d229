"""Engine agreement: the same random gaits on MuJoCo and PyBullet, per-metric differences as a table.

Usage: python benchmarks/engine_agreement.py [--n 20] [--seed 7] [--max-walk-s 4] [--workers 2] [--contact fast]
       [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np
from scipy.stats import spearmanr

from modgait.problem.config import ProblemConfig
from modgait.problem.evaluator import Evaluator
from modgait.sim.base import SimSettings

ROBOTS = {"hexapod": "tripod", "quadruped": "trot"}
METRICS = ("speed", "stability", "load", "peak_load", "max_torque_nm")


def problem(robot: str, engine: str, max_walk_s: float, contact: str = "fast") -> ProblemConfig:
    sim = SimSettings.model_validate({"settle_s": 0.3, "max_walk_s": max_walk_s, "contact": contact})
    return ProblemConfig(robot=robot, engine=engine, gait={"pattern": ROBOTS[robot]}, sim=sim)  # type: ignore[arg-type]


def random_gaits(ev: Evaluator, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return ev.lower + rng.random((n, ev.n_var)) * (ev.upper - ev.lower)


def run_pair(robot: str, n: int = 20, seed: int = 7, max_walk_s: float = 4.0, workers: int = 2,
             contact: str = "fast") -> dict[str, Any]:
    """Metrics of n random gaits on both engines: {engine: {metric: array}} plus timings (MuJoCo: `contact`)."""
    out: dict[str, Any] = {"robot": robot, "n": n, "seed": seed, "max_walk_s": max_walk_s}
    xs = None
    for engine in ("mujoco", "pybullet"):
        ev = Evaluator(problem(robot, engine, max_walk_s, contact))
        if xs is None:
            xs = random_gaits(ev, n, seed)
        t0 = time.perf_counter()
        res = ev.evaluate(xs, n_workers=workers)
        out[engine + "_wall_s"] = time.perf_counter() - t0
        m = {k: np.array([getattr(r.metrics, k) for r in res], dtype=float) for k in METRICS}
        m["fell"] = np.array([r.metrics.fell for r in res])
        m["status"] = np.array([r.metrics.status for r in res])
        out[engine] = m
        close = getattr(ev.backend, "close", None)
        if close is not None:
            close()
    return out


def table(pair: dict[str, Any]) -> list[dict[str, Any]]:
    """Per metric: mean difference (PyBullet - MuJoCo), mean |difference|, worst case, rank correlation."""
    mj, pbl = pair["mujoco"], pair["pybullet"]
    ok = (mj["status"] == "ok") & (pbl["status"] == "ok")
    rows: list[dict[str, Any]] = []
    for k in METRICS:
        a, b = mj[k][ok], pbl[k][ok]
        d = b - a
        rel = k in ("load", "peak_load", "max_torque_nm")
        dd = d / np.abs(a) if rel else d
        worst = int(np.argmax(np.abs(dd)))
        rows.append({"metric": k, "relative": rel, "mean_diff": float(dd.mean()),
                     "mean_abs_diff": float(np.abs(dd).mean()), "worst": float(dd[worst]),
                     "spearman": float(spearmanr(a, b).statistic)})
    sp_ok = (np.abs(mj["speed"]) > 0.05) | (np.abs(pbl["speed"]) > 0.05)
    sign = float(np.mean(np.sign(mj["speed"][ok & sp_ok]) == np.sign(pbl["speed"][ok & sp_ok])))
    rows.append({"metric": "fell", "relative": False,
                 "mean_diff": float(np.mean(pbl["fell"][ok]) - np.mean(mj["fell"][ok])),
                 "mean_abs_diff": float(np.mean(mj["fell"][ok] != pbl["fell"][ok])), "worst": float("nan"),
                 "spearman": float("nan"), "agree": float(np.mean(mj["fell"][ok] == pbl["fell"][ok])),
                 "speed_sign_agree": sign, "n_ok": int(ok.sum())})
    return rows


def print_table(robot: str, rows: list[dict[str, Any]]) -> None:
    print(f"\n{robot}: PyBullet - MuJoCo (load, peak_load, max_torque as fractions of MuJoCo's value)")
    print("| metric | mean diff | mean abs diff | worst | Spearman |")
    print("|---|---|---|---|---|")
    for r in rows:
        if r["metric"] == "fell":
            print(f"| fell (agreement) | {r['mean_diff']:+.2f} | {r['mean_abs_diff']:.2f} | "
                  f"agree {r['agree']:.0%} | speed sign agree {r['speed_sign_agree']:.0%} (n ok {r['n_ok']}) |")
            continue
        fmt = "{:+.1%}" if r["relative"] else "{:+.3f}"
        print(f"| {r['metric']} | {fmt.format(r['mean_diff'])} | {fmt.format(r['mean_abs_diff']).lstrip('+')} | "
              f"{fmt.format(r['worst'])} | {r['spearman']:.3f} |")


CONVERGENCE_GAITS = {  # label: (terrain, --set string or None for random gait 3 of the agreement set, walk s)
    "flat, random gait 3": ({"kind": "flat"}, None, 4.0),
    "flat, fastest": ({"kind": "flat"}, "L=0.3,V=0.15,beta=0.51,H=0.5", 8.0),
    "step, climbing": ({"kind": "step"}, "L=0.2,V=0.15,beta=0.51,H=0.4", 8.0),
}


def convergence(robot: str = "hexapod", substeps: tuple[int, ...] = (1, 2, 4), seed: int = 7) -> list[dict[str, Any]]:
    """Load statistics of a few gaits vs the physics time step (control stays at 240 Hz) on both engines."""
    from modgait.gait.params import parse_params

    rows = []
    for label, (terrain, setx, walk) in CONVERGENCE_GAITS.items():
        for engine in ("mujoco", "pybullet"):
            for k in substeps:
                sim = SimSettings(settle_s=0.3, max_walk_s=walk, cycles=8.0, substeps=k)
                cfg = ProblemConfig(robot=robot, engine=engine, gait={"pattern": ROBOTS[robot]},  # type: ignore[arg-type]
                                    terrain=terrain, sim=sim)  # type: ignore[arg-type]
                ev = Evaluator(cfg)
                x = (random_gaits(ev, 20, seed)[3] if setx is None
                     else parse_params(ev.robot.n_legs, ev.default_x(), setx))
                r = ev.evaluate(x[None], 1, keep_traces=True)[0]
                assert r.trace is not None
                f = np.linalg.norm(r.trace.joint_force[r.trace.window()], axis=-1)
                ls = f.sum(-1) / ev.geometry.weight_n
                rows.append({"gait": label, "engine": engine, "dt": f"1/{int(240 * k)}", "load": r.metrics.load,
                             "p99": r.metrics.peak_load, "max": float(ls.max()), "peak_joint_force_n": float(f.max()),
                             "p99_joint_force_n": r.metrics.max_connector_force_n, "success": r.metrics.success})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--max-walk-s", type=float, default=4.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--robots", default="hexapod,quadruped")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--contact", default="fast", help="MuJoCo contact model (sim.contact)")
    ap.add_argument("--dump", action="store_true", help="print every gait's metrics")
    ap.add_argument("--convergence", action="store_true", help="load statistics vs physics time step instead")
    a = ap.parse_args()
    if a.convergence:
        rows = convergence(seed=a.seed)
        if a.json:
            print(json.dumps(rows, indent=1))
            return
        print("| gait | engine | physics dt | f_load | peak_load (p99) | raw max sum|F|/W | raw max joint force (N) |"
              " p99 joint force (N) |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['gait']} | {r['engine']} | {r['dt']} | {r['load']:.3f} | {r['p99']:.3f} | {r['max']:.3f} | "
                  f"{r['peak_joint_force_n']:.1f} | {r['p99_joint_force_n']:.1f} |")
        return
    report = {}
    for robot in a.robots.split(","):
        pair = run_pair(robot, a.n, a.seed, a.max_walk_s, a.workers, a.contact)
        rows = table(pair)
        report[robot] = {"rows": rows, "mujoco_wall_s": pair["mujoco_wall_s"],
                         "pybullet_wall_s": pair["pybullet_wall_s"]}
        if a.dump:
            for i in range(a.n):
                print(i, " ".join(f"{k}={pair['mujoco'][k][i]:.3f}/{pair['pybullet'][k][i]:.3f}" for k in METRICS),
                      f"fell={pair['mujoco']['fell'][i]}/{pair['pybullet']['fell'][i]}")
        if not a.json:
            print_table(robot, rows)
            print(f"wall: MuJoCo {pair['mujoco_wall_s']:.1f} s, PyBullet {pair['pybullet_wall_s']:.1f} s")
    if a.json:
        print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
