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
    return 0


if __name__ == "__main__":
    sys.exit(main())
