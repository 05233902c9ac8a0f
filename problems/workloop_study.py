"""The Martin & Nichols (2018) work-loop study: every muscle, both formulations, joint and leg power.

`cyclingocp workloop` runs it.  Each muscle is an independent work-loop problem on the
muscle-tendon length it has while pedalling (gait2392 geometry, fitted paths; kinematics from
the calibrated bike or a user's file), solved in parallel processes.
"""
from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from muscles.geometry import gait2392_path
from muscles.thelen2003 import gait2392
from .bike import Bike, JointTrajectory, pedalling_kinematics
from .joint_angles import load_joint_angles
from .kinematics import FourierLength
from .martin_nichols import table1
from .workloop import WorkLoop, WorkLoopSettings

JOINTS = ("hip", "knee", "ankle")
# Thelen2003 variants: the gait2392 file's curve parameters (what Martin & Nichols used), or the
# Thelen2003Muscle class defaults of OpenSim (SPEC 2.1) with gait2392's per-muscle F_max, l_opt,
# l_slack, pennation and v_max
MODEL_VARIANTS = {
    "gait2392": {},
    "thelen2003-defaults": {"KshapeActive": 0.45, "KshapePassive": 5.0, "Af": 0.25, "Flen": 1.4,
                            "FmaxTendonStrain": 0.04, "FmaxMuscleStrain": 0.6},
}


@dataclass(frozen=True)
class WorkLoopStudySettings:
    """One settings object with documented defaults (Martin & Nichols where they apply)."""

    cadence_rpm: float = 120.0
    tau_act: float = 0.010  # [s]
    tau_deact: float = 0.040  # [s]
    muscles: tuple | None = None  # OpenSim names or Table 1 labels; None = all 38
    kinematics_file: str | None = None  # CSV/.mot/.sto joint angles; None = calibrated bike
    intervals: int = 30  # mesh intervals per cycle (30 -> 60 changes leg power by 0.03 %)
    scheme: str = "radau3"
    length_harmonics: int = 24  # Fourier series of each l_MT(t) (exact to ~1e-9 m)
    workers: int = 2
    resimulate: bool = True  # re-simulate each optimum with scipy (exact model): adds ~2 s per muscle
    model: str = "gait2392"  # muscle model variant, see MODEL_VARIANTS

    def __post_init__(self):
        if not self.cadence_rpm > 0:
            raise ValueError(f"cadence must be > 0 rpm, got {self.cadence_rpm}.")
        if not (self.tau_act > 0 and self.tau_deact > 0):
            raise ValueError("tau_act and tau_deact must be > 0 s.")
        if self.model not in MODEL_VARIANTS:
            raise ValueError(f"unknown muscle model variant '{self.model}': use one of {sorted(MODEL_VARIANTS)}.")


def resolve_muscles(requested):
    """OpenSim names (e.g. vas_lat_r) or Table 1 labels (e.g. VL) -> (label, opensim name) pairs."""
    t = table1()
    by_label = {r.muscle.lower(): (r.muscle, r.opensim_name) for r in t.itertuples()}
    by_name = {r.opensim_name.lower(): (r.muscle, r.opensim_name) for r in t.itertuples()}
    if requested is None:
        return [(r.muscle, r.opensim_name) for r in t.itertuples()]
    out, unknown = [], []
    for item in requested:
        key = item.strip().lower()
        hit = by_label.get(key) or by_name.get(key) or by_name.get(key + "_r")
        (out if hit else unknown).append(hit or item)
    if unknown:
        raise ValueError(f"unknown muscle(s) {unknown}: use Table 1 labels ({', '.join(t.muscle)}) or gait2392 "
                         f"names such as vas_lat_r.")
    return out


def joint_trajectory(settings: WorkLoopStudySettings) -> JointTrajectory:
    if settings.kinematics_file:
        return load_joint_angles(settings.kinematics_file, settings.cadence_rpm)
    return pedalling_kinematics(Bike(cadence_rpm=settings.cadence_rpm))


def solve_muscle(label, name, settings: WorkLoopStudySettings, traj: JointTrajectory):
    """Both formulations for one muscle; a plain dict (picklable), never raises for a failed solve."""
    t0 = time.perf_counter()
    path = gait2392_path(name)
    P = traj.period
    tt = np.linspace(0, P, 1440, endpoint=False)
    kin = FourierLength.fit(P, tt, path.length(traj.angles(tt)), settings.length_harmonics)
    mus = gait2392(name, **MODEL_VARIANTS[settings.model])
    wl = WorkLoop(mus, kin, WorkLoopSettings(tau_act=settings.tau_act, tau_deact=settings.tau_deact,
                                             intervals=settings.intervals, scheme=settings.scheme))
    res = wl.solve()
    out = {"label": label, "muscle": name, "joints": list(path.joints), "statuses": {}, "time_s": 0.0}
    for kind in ("free", "on_off", "free_uniform_mesh"):
        out["statuses"][kind] = res[kind].status
    out["success"] = res["on_off"].success and res["free"].success
    if res["free"].success:
        out["free_work_J"] = res["free"].work
    if res["on_off"].success:
        oo = res["on_off"]
        crank = np.arange(360.0)
        t = crank / 360.0 * P
        force = _force_on_grid(oo, t)
        q, qd = traj.angles(t), traj.velocities(t)
        ma = path.moment_arms(q)
        v_mt = kin.velocity(t)
        out.update(_timing(oo, kin, P))
        out.update({
            "work_J": oo.work, "mean_power_W": oo.work / P,
            "crank_deg": crank.tolist(), "force_N": force.tolist(), "mt_length_m": kin.length(t).tolist(),
            "power_W": (-force * v_mt).tolist(),
            "joint_power_W": {j: (ma[j] * force * qd[j]).tolist() for j in path.joints},
            "fmax_N": float(mus.max_isometric_force[0]),
        })
        if settings.resimulate:
            out["resimulated_work_J"] = oo.resimulate(cycles=2)
    out["time_s"] = time.perf_counter() - t0
    return out


def _force_on_grid(res, t):
    """Tendon force [N] of a solution at absolute times t (wrapped into the solved cycle)."""
    sol, wl = res.solution, res.problem
    P = wl.period
    mu = wl.muscle
    tt = sol.start_time + np.mod(np.asarray(t) - sol.start_time, P)
    lm = np.zeros_like(tt)
    for ps in sol.phases:
        sel = (tt >= ps.start_time - 1e-12) & (tt <= ps.start_time + ps.duration + 1e-12)
        lm[sel] = ps.interpolate("norm_fiber_length", tt[sel]) * float(mu.optimal_fiber_length[0])
    return mu.tendon_force(lm, wl.kin.length(tt))


def _timing(res, kin, P):
    tm = res.timing()
    t_short, t_end = kin.shortening_window()
    return {"onset_deg": tm["onset_deg"], "offset_deg": tm["offset_deg"],
            "shortening_start_deg": 360.0 * t_short / P, "shortening_end_deg": 360.0 * t_end / P,
            "onset_lead_ms": tm["onset_lead_before_shortening_ms"],
            "offset_lead_ms": tm["offset_lead_before_shortening_end_ms"]}


def run_study(settings: WorkLoopStudySettings, out="results/martin_nichols", log=print, executor=None):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    muscles = resolve_muscles(settings.muscles)
    traj = joint_trajectory(settings)
    log(f"work-loop study: {len(muscles)} muscles at {settings.cadence_rpm:g} rpm, tau "
        f"{settings.tau_act * 1e3:g}/{settings.tau_deact * 1e3:g} ms, {settings.intervals} intervals, "
        f"{settings.workers} worker(s)")
    results = []
    if settings.workers > 1 and len(muscles) > 1:
        pool = executor or ProcessPoolExecutor(max_workers=settings.workers)
        futures = {pool.submit(solve_muscle, lab, name, settings, traj): lab for lab, name in muscles}
        for k, fut in enumerate(as_completed(futures), 1):
            r = _safe(fut, futures[fut])
            results.append(r)
            _progress(log, k, len(muscles), r)
        if executor is None:
            pool.shutdown()
    else:
        for k, (lab, name) in enumerate(muscles, 1):
            try:
                r = solve_muscle(lab, name, settings, traj)
            except Exception as exc:  # one muscle's failure must not stop the study
                r = {"label": lab, "muscle": name, "success": False, "error": repr(exc), "statuses": {}}
            results.append(r)
            _progress(log, k, len(muscles), r)
    order = {name: i for i, (_, name) in enumerate(muscles)}
    results.sort(key=lambda r: order[r["muscle"]])
    from .martin_nichols import check_summary, kinematics_check

    check = kinematics_check(trajectory=traj)
    check.to_csv(out / "kinematics_check.csv", index=False, float_format="%.4g")
    summary = write_outputs(results, settings, traj, out, time.perf_counter() - t_start, check_summary(check))
    log(f"wrote {out}/ ({summary['wall_time_s']:.1f} s): leg power {summary['leg_power_mean_W']:.0f} W")
    return summary


def _safe(fut, label):
    try:
        return fut.result()
    except Exception as exc:
        return {"label": label, "muscle": label, "success": False, "error": repr(exc), "statuses": {}}


def _progress(log, k, n, r):
    if r.get("success"):
        log(f"  [{k:2d}/{n}] {r['label']:6s} on/off {r['work_J']:7.2f} J (free {r['free_work_J']:7.2f} J), onset "
            f"{r['onset_deg']:5.1f} deg, offset {r['offset_deg']:5.1f} deg, {r['time_s']:.1f} s")
    else:
        log(f"  [{k:2d}/{n}] {r['label']:6s} FAILED: {r.get('statuses') or r.get('error')}")


def write_outputs(results, settings, traj, out: Path, wall_time, kinematics_summary=None):
    ok = [r for r in results if r.get("success")]
    P = traj.period
    rows = []
    for r in results:
        row = {"muscle": r["label"], "opensim_name": r["muscle"], "success": r.get("success", False),
               "ipopt_status_on_off": r["statuses"].get("on_off", ""), "ipopt_status_free": r["statuses"].get("free", "")}
        if r.get("success"):
            f = np.array(r["force_N"])
            pw = np.array(r["power_W"])
            dt = P / 360.0
            row.update({
                "onset_deg": r["onset_deg"], "offset_deg": r["offset_deg"],
                "onset_lead_before_shortening_ms": r["onset_lead_ms"],
                "offset_lead_before_shortening_end_ms": r["offset_lead_ms"],
                "shortening_start_deg": r["shortening_start_deg"], "shortening_end_deg": r["shortening_end_deg"],
                "peak_force_pct_fmax": 100 * f.max() / r["fmax_N"], "mean_force_pct_fmax": 100 * f.mean() / r["fmax_N"],
                "positive_work_J": float(np.sum(np.clip(pw, 0, None)) * dt),
                "negative_work_J": float(np.sum(np.clip(pw, None, 0)) * dt),
                "net_work_J": r["work_J"], "peak_power_W": float(pw.max()), "mean_power_W": r["mean_power_W"],
                "free_excitation_work_J": r["free_work_J"],
            })
            if "resimulated_work_J" in r:
                row["resimulated_work_J"] = r["resimulated_work_J"]
                row["resimulation_relative_difference"] = (r["resimulated_work_J"] - r["work_J"]) / r["work_J"]
            for j in JOINTS:
                jp = np.array(r["joint_power_W"][j]) if j in r["joint_power_W"] else None
                row[f"peak_{j}_power_W"] = float(jp.max()) if jp is not None else np.nan
                row[f"mean_{j}_power_W"] = float(jp.mean()) if jp is not None else np.nan
        rows.append(row)
    table = pd.DataFrame(rows)
    table.to_csv(out / "muscles.csv", index=False, float_format="%.8g")
    crank = np.arange(360.0)
    by_angle = {"crank_deg": crank}
    net = {j: np.zeros(360) for j in JOINTS}
    leg = np.zeros(360)
    for r in ok:
        by_angle[f"{r['label']}_power_W"] = r["power_W"]
        leg += np.array(r["power_W"])
        for j, v in r["joint_power_W"].items():
            by_angle[f"{r['label']}_{j}_power_W"] = v
            net[j] += np.array(v)
    for j in JOINTS:
        by_angle[f"net_{j}_power_W"] = net[j]
    by_angle["leg_power_W"] = leg
    pd.DataFrame(by_angle).to_csv(out / "power_by_crank_angle.csv", index=False, float_format="%.10g")
    exp = _experimental()
    onset = np.array([r["onset_lead_ms"] for r in ok])
    offset = np.array([r["offset_lead_ms"] for r in ok])
    summary = {
        "settings": asdict(settings),
        "muscles_solved": len(ok), "muscles_failed": [r["label"] for r in results if not r.get("success")],
        "leg_power_mean_W": float(leg.mean()),
        "joint_power_mean_W": {j: float(net[j].mean()) for j in JOINTS},
        "onset_lead_before_shortening_ms": {"mean": float(onset.mean()) if len(onset) else None,
                                            "sd": float(onset.std(ddof=1)) if len(onset) > 1 else None},
        "offset_lead_before_shortening_end_ms": {"mean": float(offset.mean()) if len(offset) else None,
                                                 "sd": float(offset.std(ddof=1)) if len(offset) > 1 else None},
        "experimental": exp,
        "comparison": {"leg_power_model_over_experiment": float(leg.mean()) / exp["leg_power_avg_W"],
                       "summed_muscle_power_paper_simulation_W": exp["sim_summed_muscle_power_avg_W"],
                       **{f"{j}_power_model_minus_experiment_W": float(net[j].mean()) - exp["joint_power_avg_W"][j]
                          for j in JOINTS}},
        "resimulation_max_relative_difference": (float(table.resimulation_relative_difference.abs().max())
                                                 if "resimulation_relative_difference" in table else None),
        "solver": {"statuses": {r["label"]: r["statuses"] for r in results},
                   "total_solve_time_s": float(sum(r.get("time_s", 0.0) for r in results))},
        "wall_time_s": wall_time,
    }
    if kinematics_summary is not None:
        summary["kinematics_check"] = kinematics_summary
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    from .workloop_figures import study_figures

    study_figures(ok, net, leg, exp, out)
    return summary


def _experimental():
    from .martin_nichols import setup

    s = setup().set_index("name").value
    avg = dict(kv.strip().split(" ") for kv in s["exp_joint_power_avg"].split(";"))
    return {"leg_power_avg_W": float(s["exp_leg_power_avg"]),
            "joint_power_avg_W": {k: float(v) for k, v in avg.items()},
            "sim_summed_muscle_power_avg_W": float(s["sim_summed_muscle_power_avg"])}
