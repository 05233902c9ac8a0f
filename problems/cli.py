"""Command line: ``cyclingocp <study> [options]``.  Later studies add subcommands here."""
from __future__ import annotations

import argparse
import sys


def main(argv=None):
    p = argparse.ArgumentParser(prog="cyclingocp", description="Muscle-driven optimal control of cycling "
                                "(direct collocation with CasADi + IPOPT).")
    sub = p.add_subparsers(dest="command", metavar="command")
    d = sub.add_parser("demo", help="one gait2392 muscle on a sinusoidal length change: maximal work per cycle, "
                                    "free excitation and one onset/offset")
    d.add_argument("--out", default="results/demo", help="output folder (default: results/demo)")
    d.add_argument("--muscle", default="vas_lat_r", help="gait2392 muscle name (default: vas_lat_r)")
    d.add_argument("--frequency", type=float, default=2.0, help="cycle frequency [Hz] (default 2)")
    d.add_argument("--amplitude", type=float, default=0.04,
                   help="length amplitude, fraction of resting muscle-tendon length (default 0.04)")
    d.add_argument("--tau-act", type=float, default=10.0, help="activation time constant [ms] (default 10)")
    d.add_argument("--tau-deact", type=float, default=40.0, help="deactivation time constant [ms] (default 40)")
    d.add_argument("--intervals", type=int, default=60, help="mesh intervals per cycle (default 60)")
    w = sub.add_parser("workloop", help="Martin & Nichols 2018: every gait2392 muscle on its pedalling length "
                                        "change, optimal onset/offset and free excitation, joint and leg power")
    w.add_argument("--out", default="results/martin_nichols", help="output folder (default: results/martin_nichols)")
    w.add_argument("--cadence", type=float, default=120.0, help="cadence [rpm] (default 120)")
    w.add_argument("--tau-act", type=float, default=10.0, help="activation time constant [ms] (default 10)")
    w.add_argument("--tau-deact", type=float, default=40.0, help="deactivation time constant [ms] (default 40)")
    w.add_argument("--muscles", default=None,
                   help="comma-separated Table 1 labels or gait2392 names (default: all 38), e.g. VL,BFLH,rect_fem_r")
    w.add_argument("--kinematics", default=None,
                   help="joint angles over one cycle: CSV (crank_angle_deg or time, hip, knee, ankle in deg) "
                        "or OpenSim .mot/.sto (default: the calibrated bike)")
    w.add_argument("--intervals", type=int, default=30, help="mesh intervals per cycle (default 30)")
    w.add_argument("--workers", type=int, default=2, help="parallel processes (default 2)")
    w.add_argument("--model", default="gait2392", choices=["gait2392", "thelen2003-defaults"],
                   help="Thelen2003 curve parameters: the gait2392 file's (default, as Martin & Nichols) or "
                        "OpenSim's class defaults")
    sp = sub.add_parser("sprint", help="van Soest & Casius 2000: isokinetic sprint pedalling, optimal on/off STIM of "
                                       "8 muscles for maximal crank power at one cadence or over a sweep")
    sp.add_argument("--cadence", type=float, default=None, help="one cadence [rpm] (default 120 when no --sweep)")
    sp.add_argument("--sweep", default=None, help="cadences [rpm] as start:stop:step (e.g. 60:240:10) or a list "
                                                  "90,120,150; solves both models unless --no-activation-dynamics")
    sp.add_argument("--no-activation-dynamics", action="store_true",
                    help="only the model without activation dynamics (gamma = c STIM); same as "
                         "--model no_activation_dynamics")
    sp.add_argument("--model", choices=["standard", "no_activation_dynamics", "both"], default=None,
                    help="which model(s): default 'standard' for one cadence, 'both' for a sweep")
    sp.add_argument("--intervals", type=int, default=60, help="mesh intervals per cycle (default 60)")
    sp.add_argument("--no-activation-start", choices=["hatze_rate", "active_state"], default="hatze_rate",
                    help="how the model without activation dynamics starts from the standard model: 'hatze_rate' "
                         "(default: the Hatze-rate homotopy, 2-4 min, which also gives hatze_rate_120rpm.csv, power vs "
                         "the calcium time constant) or 'active_state' (free STIM from the standard cycle's active "
                         "state, then on/off: ~20 s where it converges, path-sensitive; the homotopy where it fails)")
    sp.add_argument("--workers", type=int, default=2, help="parallel processes (default 2)")
    sp.add_argument("--skip-failed", action="store_true",
                    help="keep points stored as failed instead of solving them again (and exit 0 with them)")
    sp.add_argument("--follow-branch", default=None, metavar="POINT",
                    help="walk the stored point POINT (e.g. no_activation_dynamics_230rpm) through the other "
                         "cadences of --sweep, replacing stored points where it gives more re-simulated power (another "
                         "local optimum), then rewrite the outputs from the stored points")
    sp.add_argument("--reroute", default=None, metavar="POINT",
                    help="solve the stored point POINT (e.g. standard_80rpm) again by free STIM at its cadence and "
                         "on/off from that (another switch order); where it gives more re-simulated power it "
                         "replaces POINT and is walked through the other cadences of --sweep as --follow-branch does, "
                         "then the outputs are rewritten from the stored points")
    sp.add_argument("--seed", default=None, metavar="POINT",
                    help="seed every point to solve from the stored point POINT (e.g. standard_200rpm) instead of "
                         "its nearest solved neighbour")
    sp.add_argument("--stored-only", action="store_true",
                    help="solve nothing: write the tables and figures from the points stored in <out>/points "
                         "(missing cadences are listed as not solved); implies --skip-failed")
    sp.add_argument("--out", default="results/van_soest", help="output folder (default: results/van_soest); "
                                                               "finished points in <out>/points are reused")
    st = sub.add_parser("startup", help="Raasch et al. 1997: two-leg maximum-speed start-up from rest, the optimal "
                        "excitations and the four-group phase-controlled strategy")
    st.add_argument("--duration", type=float, default=2.0, help="fixed time [s] whose crank progress is maximised "
                    "(default 2: about 2.7 revolutions)")
    st.add_argument("--intervals", type=int, default=60, help="mesh intervals over the start (default 60)")
    st.add_argument("--force", action="store_true", help="solve anew even where a stored optimum of the same "
                    "settings exists (default: re-solve from it, a few iterations)")
    st.add_argument("--skip-failed", action="store_true", help="keep stored failures of the same settings (reported, "
                    "exit 0) instead of solving them again")
    st.add_argument("--out", default="results/raasch", help="output folder (default: results/raasch)")
    e = sub.add_parser("emg", help="compare optimal onsets/offsets with EMG timing from a CSV")
    e.add_argument("emg_csv", help="CSV with columns muscle, onset_deg, offset_deg [, source, cadence]")
    e.add_argument("--study", default="results/martin_nichols/muscles.csv",
                   help="muscles.csv of a work-loop study (default: results/martin_nichols/muscles.csv)")
    e.add_argument("--out", default="results/martin_nichols", help="output folder")
    args = p.parse_args(argv)
    if args.command is None:
        p.print_help()
        return 0
    if args.command == "demo":
        from .demo import run_demo

        if args.frequency <= 0:
            p.error("--frequency must be > 0 Hz")
        if args.tau_act <= 0 or args.tau_deact <= 0:
            p.error("--tau-act and --tau-deact must be > 0 ms")
        summary = run_demo(args.out, args.muscle, args.frequency, args.amplitude, args.tau_act / 1000.0,
                           args.tau_deact / 1000.0, args.intervals)
        return 0 if all(summary["formulations"][k]["success"] for k in ("free", "on_off")) else 1
    if args.command == "workloop":
        from .workloop_study import WorkLoopStudySettings, run_study

        if args.cadence <= 0:
            p.error("--cadence must be > 0 rpm")
        if args.tau_act <= 0 or args.tau_deact <= 0:
            p.error("--tau-act and --tau-deact must be > 0 ms")
        settings = WorkLoopStudySettings(
            cadence_rpm=args.cadence, tau_act=args.tau_act / 1000.0, tau_deact=args.tau_deact / 1000.0,
            muscles=tuple(m for m in args.muscles.split(",") if m) if args.muscles else None,
            kinematics_file=args.kinematics, intervals=args.intervals, workers=args.workers, model=args.model)
        try:
            summary = run_study(settings, args.out)
        except ValueError as exc:  # bad input: say what and how to fix it
            p.error(str(exc))
        return 0 if not summary["muscles_failed"] else 1
    if args.command == "sprint":
        from .sprint_study import SprintStudySettings, parse_sweep, run_study

        try:
            if args.sweep is not None:
                cadences = parse_sweep(args.sweep)
            else:
                c = 120.0 if args.cadence is None else args.cadence
                if not c > 0:
                    raise ValueError(f"--cadence must be > 0 rpm, got {c:g}")
                cadences = [c]
            choice = "no_activation_dynamics" if args.no_activation_dynamics else \
                (args.model or ("both" if args.sweep is not None else "standard"))
            models = ("standard", "no_activation_dynamics") if choice == "both" else (choice,)
            settings = SprintStudySettings(cadences_rpm=tuple(cadences), models=models, intervals=args.intervals,
                                           workers=args.workers, no_activation_start=args.no_activation_start)
        except ValueError as exc:
            p.error(str(exc))
        keep = args.skip_failed or args.stored_only
        if args.follow_branch and args.reroute:
            p.error("--follow-branch and --reroute: give one (--reroute follows its own branch)")
        if args.follow_branch or args.reroute:
            from .sprint_study import follow_branch, reroute_point
            try:
                if args.reroute:
                    reroute_point(settings, args.reroute, args.out)
                else:
                    follow_branch(settings, args.follow_branch, args.out)
            except ValueError as exc:
                p.error(str(exc))
            keep = True  # then the outputs from what is stored
        try:
            summary = run_study(settings, args.out, retry_failed=not keep, seed_key=args.seed,
                                solve_missing=not (args.stored_only or args.follow_branch or args.reroute))
        except ValueError as exc:
            p.error(str(exc))
        if summary["failed_points"]:
            print(f"failed points (status in {args.out}/power_cadence.csv): {', '.join(summary['failed_points'])}")
        if summary.get("not_solved"):
            print(f"not solved (no stored point): {', '.join(summary['not_solved'])}")
        # --skip-failed regenerates from disk: stored failures are reported, not new errors
        return 0 if keep or not summary["failed_points"] else 1
    if args.command == "startup":
        from .startup import StartupSettings
        from .startup_study import run_startup

        try:
            settings = StartupSettings(duration_s=args.duration, intervals=args.intervals)
        except ValueError as exc:
            p.error(str(exc))
        summary = run_startup(settings, args.out, force=args.force, skip_failed=args.skip_failed)
        return 0 if args.skip_failed or all(s["success"] for s in summary["strategies"].values()) else 1
    if args.command == "emg":
        from .emg import compare_emg

        try:
            compare_emg(args.emg_csv, args.study, args.out)
        except (ValueError, FileNotFoundError) as exc:
            p.error(str(exc))
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
