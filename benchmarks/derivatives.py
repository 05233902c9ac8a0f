"""Benchmark: the NLP Jacobian and Hessian assembled node by node (ocp.hessian) against CasADi's,
same run, on the sprint's problems at 120 rpm (60 intervals): free STIM as SX and MX, and the
on/off problem of the committed 120 rpm point with lifted and with chained phase start times.

Per problem: build time (assembly vs a CasADi Function of the triangular Hessian and of the
Jacobian), best-of-5 time per evaluation, the ratio, and the largest difference of the values
(relative to the largest entry); the same assembly with its node functions compiled
(ocp.compiled; the first build, into an empty cache, compiles them).  Writes results/benchmarks/derivatives.json.
Run: .venv/bin/python benchmarks/derivatives.py (about 1 min).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
import timeit
from pathlib import Path

import casadi as ca
import numpy as np

from ocp import compiled, hessian
from ocp.hessian import NodeAssembly
from ocp.transcription import Transcription
from problems.sprint import IsokineticSprint, SprintSettings, StoredOnOff


def _best(f, *args):
    return min(timeit.repeat(lambda: f(*args), number=3, repeat=5)) / 3


def measure(ocp, symbolic, guess=None):
    tr = Transcription(ocp, symbolic)
    t = time.perf_counter()
    na = NodeAssembly(tr)
    H, J = na.hessian(), na.jacobian()
    build_assembled = time.perf_counter() - t
    # the same, node functions compiled (ocp.compiled) into an empty cache: the first build compiles
    with tempfile.TemporaryDirectory() as cache:
        os.environ["CYCLINGOCP_COMPILE_CACHE"] = cache
        compiled._loaded.clear()
        hessian._derivatives.clear()
        t = time.perf_counter()
        nac = NodeAssembly(tr, compiled=True)
        Hc, Jc = nac.hessian(), nac.jacobian()
        build_compiled = time.perf_counter() - t
    lf, lg = tr.X.sym("lam_f"), tr.X.sym("lam_g", tr.lbg.size)
    t = time.perf_counter()
    H_ref = ca.Function("H_ref", [tr.w, tr.constants_mx, lf, lg],
                        [ca.triu(ca.hessian(lf * tr.f + ca.dot(lg, tr.g), tr.w)[0])])
    J_ref = ca.Function("J_ref", [tr.w, tr.constants_mx], [tr.g, ca.jacobian(tr.g, tr.w)])
    build_casadi = time.perf_counter() - t
    x, p = tr.initial_guess(guess), tr.constant_values()
    lam = np.random.default_rng(0).standard_normal(tr.lbg.size)
    out = {"variables": int(tr.w.numel()), "constraints": int(tr.lbg.size), "symbolic": symbolic,
           "build_assembled_s": build_assembled, "build_casadi_s": build_casadi,
           "build_compiled_first_s": build_compiled}
    for name, mine, ref, comp, args in (("hessian", H, H_ref, Hc, (x, p, 1.0, lam)),
                                        ("jacobian", J, J_ref, Jc, (x, p))):
        a, b, c = mine(*args), ref(*args), comp(*args)
        a, b, c = (ca.DM(v[-1] if isinstance(v, (list, tuple)) else v) for v in (a, b, c))
        ta, tb, tc = _best(mine, *args), _best(ref, *args), _best(comp, *args)
        scale = max(float(ca.norm_inf(b)), 1e-300)
        out[name] = {"assembled_ms": 1e3 * ta, "casadi_ms": 1e3 * tb, "speed_up": tb / ta, "nonzeros": int(a.nnz()),
                     "max_relative_difference": float(ca.norm_inf(a - b)) / scale,
                     "compiled_ms": 1e3 * tc, "compiled_speed_up": tb / tc,
                     "compiled_max_relative_difference": float(ca.norm_inf(c - b)) / scale}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/benchmarks/derivatives.json")
    ap.add_argument("--stored", default="results/van_soest/points/standard_120rpm.json")
    args = ap.parse_args(argv)
    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0))
    stored = StoredOnOff.from_dict(json.loads(Path(args.stored).read_text())["on_off_seed"])
    results = {}
    guess = prob.reference_guess()
    results["free_stim_SX"] = measure(prob.build_free(guess), "SX")
    results["free_stim_MX"] = measure(prob.build_free(guess), "MX")
    ocp, cycle_guess, _ = prob.continued_problem(stored)
    results["on_off_lifted_MX"] = measure(ocp, "MX", cycle_guess)
    ocp, cycle_guess, _ = prob.continued_problem(stored)
    ocp.lift_phase_times = False
    results["on_off_chained_MX"] = measure(ocp, "MX", cycle_guess)
    for k, r in results.items():
        print(f"{k}: Hessian {r['hessian']['assembled_ms']:.1f} (compiled {r['hessian']['compiled_ms']:.1f}) vs "
              f"{r['hessian']['casadi_ms']:.1f} ms, Jacobian {r['jacobian']['assembled_ms']:.1f} (compiled "
              f"{r['jacobian']['compiled_ms']:.1f}) vs {r['jacobian']['casadi_ms']:.1f} ms", flush=True)
    doc = {"machine": {"python": platform.python_version(), "casadi": ca.__version__, "cpu": platform.processor()},
           "date": time.strftime("%Y-%m-%d"), "problems": results}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(doc, indent=1))


if __name__ == "__main__":
    main()
