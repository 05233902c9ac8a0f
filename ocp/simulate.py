"""Re-simulation of a solution's controls with an independent integrator (scipy solve_ivp)."""
from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp


def resimulate(solution, rhs=None, x0=None, rtol=1e-10, atol=1e-10, method="DOP853", max_step=np.inf):
    """Integrate every phase in turn from the solution's initial state, controls interpolated.

    ``rhs(t, x, phase_solution)`` may be given (required when a phase has algebraic variables,
    e.g. an explicit muscle model checking an implicit one); by default the phase's own dynamics
    are used.  States pass to the next phase by name.  Returns a list of dicts with times ``t``,
    simulated ``states`` {name: array} and the largest deviation ``max_error`` {name: float}
    from the collocation states at the state nodes.
    """
    out = []
    carry = None
    for ps in solution.phases:
        ph = ps.phase
        states = ph.of_kind("state")
        sizes = [v.size for v in states]
        if x0 is not None and carry is None:
            start = np.asarray(x0, float)
        elif carry is not None:
            start = np.concatenate([carry.get(v.name, np.atleast_1d(ps.interpolate(v.name, ps.start_time)).ravel())
                                    for v in states])
        else:
            start = np.concatenate([np.atleast_1d(ps.interpolate(v.name, ps.start_time)).ravel() for v in states])
        if rhs is None:
            if ph.of_kind("algebraic"):
                raise ValueError(f"phase '{ph.name}' has algebraic variables: pass rhs(t, x, phase_solution).")
            ocp = solution.problem
            signals = solution._signals[ph.index]
            f = ca.Function("f", [ph.time, ph.symbols("state"), ph.symbols("control"),
                                  ca.vertcat(*[p.symbol for p in ocp.parameters]) if ocp.parameters else ca.SX(0, 1),
                                  ca.vertcat(*[c.symbol for c in ocp.constants]) if ocp.constants else ca.SX(0, 1),
                                  ca.vertcat(*[g.symbol for g in signals]) if signals else ca.SX(0, 1)],
                            [ph.state_rates()])
            pvals = np.concatenate([solution.parameters[p.name] for p in ocp.parameters]) if ocp.parameters \
                else np.zeros(0)
            cvals = np.concatenate([solution.constants[c.name] for c in ocp.constants]) if ocp.constants \
                else np.zeros(0)
            controls = ph.of_kind("control")

            def fun(t, x, ps=ps, f=f, controls=controls, pvals=pvals, cvals=cvals, signals=signals):
                u = np.concatenate([np.atleast_1d(ps.interpolate(v.name, t)).ravel() for v in controls]) \
                    if controls else np.zeros(0)
                s = np.concatenate([g.values([t]).ravel() for g in signals]) if signals else np.zeros(0)
                return np.array(f(t, x, u, pvals, cvals, s)).ravel()
        else:
            def fun(t, x, ps=ps):
                return np.asarray(rhs(t, x, ps), float).ravel()
        t_end = ps.start_time + ps.duration
        # compare at the state nodes, where the transcription defines the states exactly
        t_eval = np.clip(ps.state_time, ps.start_time, t_end)
        sol = solve_ivp(fun, (ps.start_time, t_end), start, method=method, rtol=rtol, atol=atol,
                        t_eval=t_eval, max_step=max_step)
        if not sol.success:
            raise RuntimeError(f"re-simulation of phase '{ph.name}' failed: {sol.message}")
        sim, err = {}, {}
        row = 0
        for v, n in zip(states, sizes):
            sim[v.name] = sol.y[row:row + n] if n > 1 else sol.y[row]
            ref = ps.nodes(v.name)[1]
            err[v.name] = float(np.max(np.abs(np.atleast_2d(ref) - np.atleast_2d(sim[v.name]))))
            row += n
        carry = {v.name: sol.y[sum(sizes[:i]):sum(sizes[:i + 1]), -1] for i, v in enumerate(states)}
        out.append({"phase": ph.name, "t": sol.t, "states": sim, "max_error": err})
    return out
