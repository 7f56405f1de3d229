"""modgait's Python API in one page: evaluate a gait, optimise on a small budget, read the run back, pick a gait.

    python examples/api_quickstart.py [RUN_FOLDER]      # default runs/api-quickstart (about 10 s on 2 cores)

The budget is tiny (population 12, 2 generations, 1.5 s walks) so that it runs in seconds; the paper's budget
is modgait.optimize(..., pop_size=91, generations=10) with the default 20 s walking window.
"""

from __future__ import annotations

import sys
from pathlib import Path

import modgait

SMALL = {"sim": {"max_walk_s": 1.5}, "objective_settings": {"min_cycles": 0}}


def main(out: Path) -> None:
    """Evaluate, optimise, load, pick and re-simulate; print what each step returns."""
    # 1. one gait: the mid-range trot with a lower swing height
    r = modgait.evaluate("quadruped", "trot", params={"H": 0.2}, keep_trace=True, **SMALL)
    print("evaluate:", {k: round(v, 4) for k, v in r.objectives.items()}, "success:", r.metrics.success)
    frame = r.trace_frame()
    print(f"  trace: {len(frame)} samples, mean joint load while walking {frame[frame.walking].load.mean():.3f} W")

    # 2. an optimisation (NSGA-III): returns the run, also on disk in `out`
    run = modgait.optimize("quadruped", "trot", out=out, pop_size=12, generations=2, runner="serial", **SMALL)
    print(f"optimize: {run.n_evaluations} evaluations, {len(run.pareto)} Pareto solutions in {run.path}")

    # 3. read it back and choose: the knee point, or by priority
    run = modgait.load_run(out)
    cols = ["eval_id", "speed", "stability", "load", "success"]
    print(run.pareto[cols].sort_values("speed", ascending=False).head().to_string(index=False))
    knee = run.knee()
    fastest = run.pick(prefer="speed")
    print(f"knee point: eval {int(knee.eval_id)}; fastest: eval {int(fastest.eval_id)}")

    # 4. re-simulate the knee point: the same objectives as stored in the run
    again = run.evaluate(int(knee.eval_id))
    print("re-simulated knee:", {k: round(v, 4) for k, v in again.objectives.items()},
          "stored:", {k: round(float(knee[k]), 4) for k in again.objectives})


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs/api-quickstart"))
