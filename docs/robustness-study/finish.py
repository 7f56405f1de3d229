"""Finish benchmarks/robustness_study.py from its run stores when the script stopped at the robust step (the robust
run was started ahead of it by robust_run.py and was still being written): the robust run's study, then
study.json and the tables from what every store holds (the same fields as the script's pareto_summary)."""
import json, math, os, re, subprocess, sys, time
from pathlib import Path
sys.path.insert(0, "/work/study3/benchmarks")
import robustness_study as rs  # noqa: E402
from modgait.optimize.robustness import study_robustness
from modgait.store.runstore import RunStore

OUT = Path("/work/studies/robustness-p91")
LOG = Path("/work/studies/robustness-p91.log")
EXTRA = Path("/work/studies/robust-extra")
SAMPLES = 16
runtime = {"runner": "processes", "workers": 0}


def alive(pattern):
    return subprocess.run(["pgrep", "-f", pattern], capture_output=True).returncode == 0


while alive("robustness_study.py") or not (EXTRA / "robust_run.json").exists():
    if (OUT / "study.json").exists():
        print("the script finished by itself"); sys.exit(0)
    time.sleep(20)
if (OUT / "study.json").exists():
    print("the script finished by itself"); sys.exit(0)


def from_store(run):
    with RunStore(run) as st:
        rob = st.robustness()
    sols = []
    for _, r in rob.iterrows():
        sols.append({"eval_id": int(r["eval_id"]), "success_rate": float(r["success_rate"]),
                     "fall_rate": float(r["fall_rate"]), "torque_violation_rate": float(r["torque_violation_rate"]),
                     "nominal": json.loads(r["nominal_json"]),
                     **{o: {s: float(r[f"{o}_{s}"]) for s in ("mean", "p05", "p95")} for o in ("speed", "stability", "load")}})
    return {"solutions": sols}


log = LOG.read_text()
walls = {m[1]: float(m[2]) for m in re.finditer(r"\] (\S+): 1001 evaluations, Pareto \d+, (\d+) s", log)}
swalls = {m[1]: float(m[2]) for m in re.finditer(r"\] (\S+): default worlds, mean success rate [\d.]+ \((\d+) s\)", log)}
out = {"budget": {"pop": 91, "partitions": 12, "generations": 10, "seed": 1, "samples": SAMPLES, "robust_samples": 8,
                  "robust_stat": "cvar:0.2", "workers": 2, "max_walk_s": None},
       "argv": ["--out", str(OUT), "--samples", str(SAMPLES)], "finished_by": "robust-extra/finish.py", "cells": {}}
for robot, gait, terrain in rs.CELLS:
    name = f"{robot}-{gait}-{terrain}"
    cell = {"optimize_wall_s": walls.get(name, math.nan), "study_wall_s": swalls.get(name, math.nan),
            "default": rs.pareto_summary(OUT / name, from_store(OUT / name))}
    if terrain == "slope":
        dist = rs.heavy_slippery(robot)
        cell["heavy_slippery"] = {"distribution": dist.model_dump(), **rs.pareto_summary(OUT / f"{name}-heavy",
                                                                                         from_store(OUT / f"{name}-heavy"))}
    out["cells"][name] = cell
rr = json.loads((EXTRA / "robust_run.json").read_text())
run = OUT / "hexapod-tetrapod-slope-robust"
t0 = time.perf_counter()
study = study_robustness(run, None, SAMPLES, 0, None, runtime, progress=False)
with RunStore(run) as st:
    ev, gens = st.evaluations(), st.generations()
n_sim = len(ev) * 8
eval_s = float(gens["eval_wall_s"].sum())
robust = {"optimize_wall_s": rr["wall_s"], "simulations": n_sim, "eval_wall_s": eval_s,
          "core_s_per_simulation": eval_s * 2 / n_sim, "cpu_s": rr["cpu_self_s"] + rr["cpu_children_s"],
          "cpu_s_per_simulation": (rr["cpu_self_s"] + rr["cpu_children_s"]) / n_sim,
          "study_wall_s": study["wall_s"], "study_s_per_eval": study["seconds_per_evaluation"],
          "default": rs.pareto_summary(run, study)}
overhead = rr["wall_s"] - eval_s
robust["projection"] = {"this_machine_paper_budget_s": n_sim * robust["core_s_per_simulation"] / 2 + overhead,
                        "dask": {n: n_sim * robust["core_s_per_simulation"] / n + overhead for n in (8, 32, 128)},
                        "note": "wall-time cost per simulation on this loaded machine (pessimistic); see cpu_s_per_simulation"}
out["robust"] = robust
out["total_wall_s"] = math.nan
(OUT / "study.json").write_text(json.dumps(out, indent=1, default=float))
print(rs.markdown(out))
