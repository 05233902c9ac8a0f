"""Benchmark: the Raasch et al. (1997) start-up (2 s, 60 intervals) from a cold start.

Times each stage of the optimal problem (the reserve continuation from the ramp guess) and of the
four-group strategy continued from that optimum (tie weights, then the exact tie), against the
issue's target of 3 minutes for the start-up problem.  Baseline in the same run: the optimal
problem without the reserve continuation (reserves fixed at zero from the ramp guess, the same
solver and iteration limit), to show what the continuation buys.

Writes results/benchmarks/startup.json.  Run: .venv/bin/python benchmarks/startup.py (measured
2026-12-15: about 42 min, the four-group continuation 24 of them).
"""
from __future__ import annotations

import json
import platform
import time
from dataclasses import asdict
from pathlib import Path

from problems.startup import StartupProblem, StartupSettings, without_reserves


def main(out="results/benchmarks/startup.json"):
    settings = StartupSettings()
    record = {"settings": asdict(settings), "machine": platform.platform(), "target_s": 180.0}
    t0 = time.perf_counter()
    p = StartupProblem(settings)
    opt = p.solve(strategy="optimal", log=print)
    record["optimal"] = {"wall_s": time.perf_counter() - t0, "status": opt.status, "stages": opt.history,
                         "crank_progress_rad": opt.crank_progress_rad if opt.success else None}
    if opt.success:
        t1 = time.perf_counter()
        fg = p.solve_four_group_from(opt, log=print)
        record["four_group"] = {"wall_s": time.perf_counter() - t1, "status": fg.status, "stages": fg.history,
                                "crank_progress_rad": fg.crank_progress_rad if fg.success else None}
    # baseline: no reserve continuation (reserves fixed at zero from the ramp guess)
    base = StartupProblem(settings)
    ocp = without_reserves(base.build(strategy="optimal"))
    t2 = time.perf_counter()
    sol = base.solver.solve(ocp)
    record["baseline_no_continuation"] = {"wall_s": time.perf_counter() - t2, "status": sol.status,
                                          "iterations": sol.stats.get("iter_count"),
                                          "crank_progress_rad": float(sol.value(ocp.crank_progress))
                                          if sol.success else None}
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(json.dumps(record, indent=1, default=float))
    print(json.dumps({k: {kk: v for kk, v in r.items() if kk != "stages"} for k, r in record.items()
                      if isinstance(r, dict) and "wall_s" in r}, indent=1, default=float))


if __name__ == "__main__":
    main()
