"""Benchmark: the Raasch start-up's optimal strategy from a cold start with the node-by-node
Jacobian and Hessian (ocp.hessian, the default) and with CasADi's own, one after the other in the
same run (each in its own process: the solver caches compiled NLPs).

Writes results/benchmarks/startup_derivatives.json.  Run: .venv/bin/python
benchmarks/startup_derivatives.py (about 8 min on 2 cores).
"""
from __future__ import annotations

import json
import platform
import subprocess
import sys
import time
from pathlib import Path


def one(assembled):
    import ocp.solver as solver

    init = solver.IpoptSolver.__init__

    def with_choice(self, *args, **kwargs):
        kwargs.setdefault("assembled", assembled)
        init(self, *args, **kwargs)
    solver.IpoptSolver.__init__ = with_choice
    from problems.startup import StartupProblem, StartupSettings

    t0 = time.perf_counter()
    opt = StartupProblem(StartupSettings()).solve(strategy="optimal", log=print)
    return {"assembled": assembled, "wall_s": time.perf_counter() - t0, "status": opt.status,
            "crank_progress_rad": opt.crank_progress_rad if opt.success else None,
            "stages": [{k: h.get(k) for k in ("status", "iterations")} for h in opt.history]}


def main(out="results/benchmarks/startup_derivatives.json"):
    runs = []
    for assembled in (True, False):
        res = subprocess.run([sys.executable, __file__, "--one", str(int(assembled))], capture_output=True, text=True,
                             check=True)
        runs.append(json.loads(res.stdout.strip().splitlines()[-1]))
        print(f"assembled={assembled}: {runs[-1]['wall_s']:.0f} s, {runs[-1]['crank_progress_rad']} rad", flush=True)
    doc = {"machine": platform.platform(), "date": time.strftime("%Y-%m-%d"), "target_s": 180.0, "runs": runs,
           "ratio_casadi_over_assembled": runs[1]["wall_s"] / runs[0]["wall_s"]}
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(json.dumps(doc, indent=1))


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--one":
        print(json.dumps(one(bool(int(sys.argv[2])))))
    else:
        main()
