"""The robust run of benchmarks/robustness_study.py (hexapod tetrapod slope, K=8 CVaR_0.2), started ahead of the
script with exactly its settings so that the script reuses it."""
import json, os, time
from pathlib import Path
from modgait.optimize.run import run_optimization
from modgait.problem.config import build_problem
from modgait.problem.optimize_config import build_optimize_config

problem = build_problem(None, {"robot": "hexapod", "gait": {"pattern": "tetrapod"}, "terrain": {"kind": "slope"},
                               "sim": {"max_walk_s": None}, "objectives": {"min_cycles": None}})
cfg = build_optimize_config(None, problem, {"pop_size": 91, "partitions": 12, "generations": 10, "seed": 1,
                                            "runner": "processes", "workers": 0, "robust_samples": 8,
                                            "robust_stat": "cvar:0.2"})
run = Path("/work/studies/robustness-p91/hexapod-tetrapod-slope-robust")
t0, c0 = time.perf_counter(), os.times()
s = run_optimization(cfg, run, progress=False)
c1 = os.times()
out = {"wall_s": time.perf_counter() - t0, "reused": s.reused, "n_evaluations": s.n_evaluations,
       "pareto": len(s.pareto), "cpu_children_s": (c1.children_user + c1.children_system) - (c0.children_user + c0.children_system),
       "cpu_self_s": (c1.user + c1.system) - (c0.user + c0.system), "load_start": os.getloadavg()}
Path("/work/studies/robust-extra/robust_run.json").write_text(json.dumps(out, indent=1))
print(out)
