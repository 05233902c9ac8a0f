"""Benchmark: the power-cadence sweep of the isokinetic sprint from scratch, both models (issue 4's
target: 19 cadences x 2 models in 10 min on 2 cores).

What ``cyclingocp sprint --sweep 60:240:10`` does in an empty folder: the standard 120 rpm point
from a cold start, every other standard point continued in cadence from its nearest solved
neighbour, the 120 rpm point of the model without activation dynamics by the Hatze-rate homotopy
from the standard one, its other points continued in cadence; each point then rebalances its mesh,
solves its free-STIM bound and re-simulates its on/off optimum; points reached by the free-STIM
route are followed back (``follow_new_branch``).  (Not included: the branch walks of
``make sprint-sweep`` from stored points.)  Each point's time is split into its parts from its own
records; a point replaced by a follow-back counts with its final solution only.

Baseline in the same run (``--baseline``, on by default): the same per-point work from a cold start
at every cadence of the standard model (no continuation), on the same 2 workers.  The sweep starts
with an empty cache of compiled node functions (ocp.compiled), so it pays for compiling them; the
baseline, after it, finds them compiled.

Writes results/benchmarks/sprint_sweep.json and .png.  Run: .venv/bin/python benchmarks/sprint_sweep.py
(about 24 min on 2 cores: 12 min of sweep and 12 min of baseline, 2026-12-17).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

from problems.sprint_study import SprintStudySettings, parse_sweep, point_args, point_key, run_study, solve_point
from problems.sweep import load_point, run_sweep

TARGET_S = 600.0  # issue 4: the full sweep, 19 cadences x 2 models, in under 10 minutes
COMMITTED = Path("results/van_soest/points")


def parts_of(point):
    """A point's time [s] split as its ``timing_s`` record does: its on/off optimum (under the
    route it took: cold chain, walk in cadence, or the Hatze-rate homotopy from the other model),
    mesh rebalance, free-STIM bound, checks (re-simulation, trajectories, switch prices, and the
    optimum's rebuild where they ran in another process than the optimum); and the
    share of failed continuation steps (each at SprintStudySettings.continuation_max_iter, then the step is halved)."""
    timing = point.get("timing_s") or {}
    seed = point.get("seeded_by")
    route = "cold_s" if not seed else ("walk_s" if seed.startswith(point.get("model", "")) else "homotopy_s")
    parts = {k: 0.0 for k in ("cold_s", "walk_s", "homotopy_s")}
    parts[route] = float(timing.get("on_off", point.get("time_s") or 0.0))
    parts.update(rebalance_s=float(timing.get("rebalance", 0.0)), bound_s=float(timing.get("bound", 0.0)),
                 checks_s=float(timing.get("checks", 0.0)) + float(timing.get("rebuild", 0.0)))
    failed = [st for st in point.get("continuation") or []
              if st.get("hatze_m") is None and "from_active_state" not in st and not st.get("success")]
    parts["failed_steps"] = len(failed)
    parts["failed_steps_s"] = sum(float(st.get("build_and_solve_time_s") or 0.0) for st in failed)
    return parts


def _commit():
    """The git commit measured (with '+changes' if the tree differs from it), or None: the tree this
    file is in, not the working directory's (a run from a worktree measures that worktree's code)."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True,
                              cwd=here)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True,
                               cwd=here)
    except (OSError, subprocess.CalledProcessError):
        return None
    return head.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")


def row_of(point, key):
    committed = load_point(COMMITTED, key)
    row = {"key": key, "model": point.get("model"), "cadence_rpm": point.get("cadence_rpm"),
           "success": bool(point.get("success")), "status": point.get("status"), "seeded_by": point.get("seeded_by"),
           "time_s": point.get("time_s"), "on_off_power_W": point.get("on_off_power_W"),
           "rebalance": (point.get("mesh_rebalance") or {}).get("status"), "bound": point.get("free_bound_status")}
    row.update(parts_of(point))
    if committed and committed.get("success") and point.get("success"):
        row["committed_power_W"] = committed["on_off_power_W"]
        row["relative_to_committed"] = point["on_off_power_W"] / committed["on_off_power_W"] - 1.0
    return row


def sweep(cadences, models, workers, folder, log):
    settings = SprintStudySettings(cadences_rpm=tuple(cadences), models=tuple(models), workers=workers)
    t0 = time.perf_counter()
    run_study(settings, out=folder, log=log)
    wall = time.perf_counter() - t0
    rows = [row_of(load_point(Path(folder) / "points", point_key(m, c)) or {}, point_key(m, c))
            for m in models for c in cadences]
    return wall, rows


def cold_baseline(cadences, workers, folder, log):
    """Every standard cadence solved as the sweep's first point is (cold chain, rebalance, bound,
    re-simulation), without a neighbour to continue from."""
    settings = SprintStudySettings(cadences_rpm=tuple(cadences), models=("standard",), workers=workers)
    points = [(point_key("standard", c), point_args(settings, "standard", c)) for c in cadences]
    t0 = time.perf_counter()
    res = run_sweep(points, partial(solve_point, study=settings), Path(folder) / "points", workers=workers, log=log)
    wall = time.perf_counter() - t0
    return wall, [row_of(res[k] or {}, k) for k, _ in points]


def _cpu():
    try:
        names = [ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                 if ln.startswith("model name")]
    except OSError:
        names = []
    return {"cpu": names[0] if names else platform.processor() or None, "cores": os.cpu_count()}


def machine_speed(repeats=3):
    """How fast this machine solves the sweep's kind of NLP, for comparing runs across machines (the
    same code took 694 s on one of these 2-core machines and 1216 s on another): the committed
    standard 150 rpm point solved at 160 rpm (on/off, 60 intervals, warm start; 89 iterations on
    2026-12-19), ``repeats`` times in this process; the median IPOPT time per iteration and the
    median time outside IPOPT (building).  Run after the sweep (its node functions are then
    compiled)."""
    from dataclasses import replace

    from problems.sprint import IsokineticSprint, StoredOnOff
    from problems.sprint_study import _point_settings

    point = load_point(COMMITTED, point_key("standard", 150.0))
    if not point:
        return None
    stored = StoredOnOff.from_dict(point["on_off_seed"])
    study = SprintStudySettings()
    settings = replace(_point_settings(point_args(study, "standard", 160.0), study), max_iter=300)
    runs = []
    for _ in range(repeats):
        prob = IsokineticSprint(settings)
        t0 = time.perf_counter()
        sol = prob.solve_on_off_continued(stored, update_order=False)
        total = time.perf_counter() - t0
        runs.append({"status": sol.status, "iterations": sol.solution.iterations, "ipopt_s": sol.solution.wall_time,
                     "build_and_solve_s": total})
    ms = sorted(1e3 * r["ipopt_s"] / max(r["iterations"], 1) for r in runs)[len(runs) // 2]
    build = sorted(r["build_and_solve_s"] - r["ipopt_s"] for r in runs)[len(runs) // 2]
    return {"what": "the committed standard 150 rpm point solved at 160 rpm (on/off, warm start), one process",
            "ipopt_ms_per_iteration": ms, "build_s": build, "runs": runs}


def totals(rows):
    keys = ("cold_s", "walk_s", "homotopy_s", "rebalance_s", "bound_s", "checks_s", "failed_steps_s")
    out = {}
    for m in sorted({r["model"] for r in rows if r["model"]}):
        rs = [r for r in rows if r["model"] == m]
        out[m] = {"points": len(rs), "solved": sum(r["success"] for r in rs),
                  "point_time_s": sum(float(r["time_s"] or 0.0) for r in rs),
                  **{k: sum(float(r.get(k) or 0.0) for r in rs) for k in keys},
                  "failed_steps": sum(int(r.get("failed_steps") or 0) for r in rs),
                  "rebalance_failed": sum(1 for r in rs if r["success"] and r["rebalance"] not in
                                          (None, "Solve_Succeeded", "already balanced")),
                  "bound_failed": sum(1 for r in rs if r["success"] and r["bound"] != "Solve_Succeeded"),
                  "within_0.1_percent_of_committed": sum(1 for r in rs if abs(r.get("relative_to_committed", 1.0)) < 1e-3)}
    return out


def plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parts = ("cold_s", "walk_s", "homotopy_s", "rebalance_s", "bound_s", "checks_s")
    labels = ("on/off: cold chain", "on/off: walk in cadence", "on/off: Hatze-rate homotopy", "mesh rebalance",
              "free-STIM bound", "checks")
    models = [m for m in ("standard", "no_activation_dynamics") if any(r["model"] == m for r in result["sweep"]["points_detail"])]
    fig, axes = plt.subplots(1, len(models), figsize=(6.5 * len(models), 4.2), squeeze=False)
    for ax, m in zip(axes[0], models):
        rows = sorted((r for r in result["sweep"]["points_detail"] if r["model"] == m), key=lambda r: r["cadence_rpm"])
        x = [r["cadence_rpm"] for r in rows]
        bottom = [0.0] * len(rows)
        for p, lab in zip(parts, labels):
            h = [float(r.get(p) or 0.0) for r in rows]
            ax.bar(x, h, bottom=bottom, width=7, label=lab)
            bottom = [b + v for b, v in zip(bottom, h)]
        for r, b in zip(rows, bottom):
            if not r["success"]:
                ax.annotate("failed", (r["cadence_rpm"], b), ha="center", va="bottom", fontsize=7, color="red")
        ax.set_xlabel("cadence [rpm]")
        ax.set_ylabel("time of the point [s] (one worker)")
        ax.set_title(m.replace("_", " "))
    axes[0][0].legend(fontsize=8)
    s = result["sweep"]
    unfinished = f" ({len(s['unfinished'])} point stopped unfinished: at least)" if s.get("unfinished") else ""
    fig.suptitle(f"sprint sweep from scratch, {s['points']} points on {result['workers']} workers{unfinished}: "
                 f"{s['wall_s'] / 60:.1f} min, {s['solved']}/{s['points']} solved "
                 f"(target {TARGET_S / 60:.0f} min)" + (f"; cold start at every standard cadence: "
                                                         f"{result['baseline']['wall_s'] / 60:.1f} min, "
                                                         f"{result['baseline']['solved']}/{result['baseline']['points']} solved"
                                                         if result.get("baseline") else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sweep", default="60:240:10", help="cadences [rpm], as for cyclingocp sprint --sweep")
    p.add_argument("--models", default="standard,no_activation_dynamics")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--baseline", action=argparse.BooleanOptionalAction, default=True,
                   help="also solve every standard cadence from a cold start (the same run's baseline)")
    p.add_argument("--keep", default=None, help="keep the sweep's points in this folder (default: a temporary one)")
    p.add_argument("--out", default="results/benchmarks/sprint_sweep.json")
    p.add_argument("--plot-only", action="store_true", help="redraw the figure from --out")
    p.add_argument("--speed-only", action="store_true",
                   help="print this machine's speed on one continued solve (as the benchmark records it) and stop")
    p.add_argument("--warm-compile-cache", action="store_true",
                   help="reuse the compiled node functions of earlier runs (default: an empty cache, so the "
                        "sweep pays for compiling them, as a first run on a new machine does)")
    args = p.parse_args(argv)
    if args.speed_only:
        print(json.dumps({**_cpu(), "speed": machine_speed()}, indent=1))
        return 0
    if args.plot_only:
        plot(json.loads(Path(args.out).read_text()), Path(args.out).with_suffix(".png"))
        return 0
    cadences, models = parse_sweep(args.sweep), [m.strip() for m in args.models.split(",") if m.strip()]
    t_start = time.perf_counter()

    def log(msg):
        print(f"[{time.perf_counter() - t_start:7.1f} s] {msg}", flush=True)

    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="sprint_sweep_"))
    if (work / "sweep" / "points").exists() and any((work / "sweep" / "points").iterdir()):
        raise SystemExit(f"{work / 'sweep' / 'points'} is not empty: a benchmark from scratch needs an empty folder.")
    if not args.warm_compile_cache:  # worker processes inherit it
        os.environ["CYCLINGOCP_COMPILE_CACHE"] = str(work / "compiled")
    try:
        wall, rows = sweep(cadences, models, args.workers, work / "sweep", log)
        log("machine speed (one continued solve, three times) ...")
        speed = machine_speed()
        result = {"machine": {"python": platform.python_version(), "platform": platform.platform(), **_cpu(),
                              "speed": speed},
                  "date": time.strftime("%Y-%m-%d"), "code": _commit(), "workers": args.workers, "target_s": TARGET_S,
                  "compile_cache": "reused" if args.warm_compile_cache else "empty at the start of the sweep",
                  "sweep": {"cadences_rpm": cadences, "models": models, "points": len(rows),
                            "solved": sum(r["success"] for r in rows), "wall_s": wall,
                            "by_model": totals(rows), "points_detail": rows}}
        if args.baseline and "standard" in models:
            b_wall, b_rows = cold_baseline(cadences, args.workers, work / "baseline", log)
            std = {r["cadence_rpm"]: r for r in rows if r["model"] == "standard"}
            for r in b_rows:
                s = std.get(r["cadence_rpm"])
                if r["success"] and s and s["success"]:
                    r["relative_to_sweep"] = r["on_off_power_W"] / s["on_off_power_W"] - 1.0
            result["baseline"] = {"what": "cold chain, rebalance, bound and re-simulation at every standard cadence",
                                  "wall_s": b_wall, "points": len(b_rows), "solved": sum(r["success"] for r in b_rows),
                                  "by_model": totals(b_rows), "points_detail": b_rows}
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1) + "\n")
        plot(result, out.with_suffix(".png"))
        log(f"sweep {wall / 60:.1f} min for {len(rows)} points (target {TARGET_S / 60:.0f} min); wrote {out}")
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
