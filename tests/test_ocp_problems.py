"""Known-answer problems for the collocation core: phases, periodicity, parameters, failure."""
import casadi as ca
import numpy as np
import pytest

from ocp import Free, IpoptSolver, OptimalControlProblem, Solution, SolveFailedError
from ocp.simulate import resimulate


def bang_bang(scheme="radau3"):
    """Minimum-time double integrator 0 -> 1 at rest, |u| <= 1: switch at t = 1, T = 2."""
    ocp = OptimalControlProblem("min_time")
    accel = ocp.add_phase(Free(0.01, 10, 0.3), 4, scheme, name="accelerate")
    x = accel.state("x", initial=0.0)
    v = accel.state("v", initial=0.0)
    accel.dynamics({x: v, v: 1.0})
    brake = ocp.add_phase(Free(0.01, 10, 0.3), 4, scheme, name="brake")
    x2 = brake.state("x", final=1.0)
    v2 = brake.state("v", final=0.0)
    brake.dynamics({x2: v2, v2: -1.0})
    ocp.minimize(accel.duration + brake.duration)
    return ocp


@pytest.mark.parametrize("scheme,symbolic", [("radau3", "MX"), ("legendre2", "MX"), ("trapezoidal", "MX"),
                                             ("hermite-simpson", "MX"), ("radau3", "SX"), ("hermite-simpson", "SX")])
def test_bang_bang_switching_time_is_a_phase_boundary(scheme, symbolic):
    sol = IpoptSolver(symbolic=symbolic).solve(bang_bang(scheme))
    assert sol.success
    assert sol.durations[0] == pytest.approx(1.0, abs=1e-6)
    assert sol.objective == pytest.approx(2.0, abs=1e-6)
    # states continuous across the boundary, and the dynamics re-simulate
    assert sol.phase("brake").interpolate("v", sol.phase("brake").start_time) == pytest.approx(1.0, abs=1e-6)
    for seg in resimulate(sol):
        assert max(seg["max_error"].values()) < 1e-6


def rest_to_rest(name, duration, intervals, u_max):
    """A double integrator moved 0 -> 1, at rest at both ends, |u| <= u_max, in one phase of
    ``duration``: (problem, phase, u), its objective still to set."""
    ocp = OptimalControlProblem(name)
    ph = ocp.add_phase(duration, intervals, "radau3")
    x = ph.state("x", initial=0.0, final=1.0)
    v = ph.state("v", initial=0.0, final=0.0)
    u = ph.control("u", -u_max, u_max)
    ph.dynamics({x: v, v: u})
    return ocp, ph, u


def min_time_free_control(intervals):
    """Minimum time 0 -> 1 at rest, |u| <= 1, one phase: T = 2 (bang-bang u)."""
    ocp, ph, _ = rest_to_rest("min_time_free_u", Free(0.1, 10, 1.0), intervals, 1.0)
    ocp.minimize(ph.duration)
    return ocp


def _rest_to_rest_in(u_max, duration_guess, scale=None):
    """Minimum effort 0 -> 1 at rest with a free duration in [1, 3] s and a time cost, |u| <= a
    constant ``u_max``: the same NLP structure for every u_max and duration guess, given the
    duration's scale."""
    ocp = OptimalControlProblem("shared")
    ph = ocp.add_phase(Free(1.0, 3.0, duration_guess, scale), 10, "radau3")
    x = ph.state("x", initial=0.0, final=1.0)
    v = ph.state("v", initial=0.0, final=0.0)
    u = ph.control("u", -10, 10)
    ph.dynamics({x: v, v: u})
    ph.path_constraint(u / ocp.constant("u_max", u_max), lower=-1.0, upper=1.0)
    ocp.minimize(ph.integral(u ** 2) + 0.5 * ph.duration)
    return ocp


def test_problems_of_one_structure_share_a_built_solver_and_solve_as_if_built_apart():
    """Two problems whose NLPs differ only in a constant and a guess (a continuation step) share one
    built IPOPT instance (ocp.solver's structure key); each solves as a solver built for it alone
    does.  A problem of another structure (another duration scale: a number inside the NLP) is
    built anew."""
    import ocp.solver as solver_module

    solver = IpoptSolver()
    # (the first problem of a structure in a process is built apart: the node Function all later
    # ones share was made from its symbols, so its objective's constant symbol is that Function's
    # own node and serialises once, a later problem's is another node of the same name)
    solver.solve(_rest_to_rest_in(3.0, 1.5, scale=2.0))
    first = solver.solve(_rest_to_rest_in(4.0, 2.0, scale=2.0))
    before = dict(solver_module.stats)
    ocp2 = _rest_to_rest_in(0.5, 1.2, scale=2.0)  # unconstrained |u| reaches 0.71
    second = solver.solve(ocp2)
    assert solver_module.stats["shared"] == before["shared"] + 1
    assert solver_module.stats["built"] == before["built"]
    other = _rest_to_rest_in(0.5, 1.2)  # its scale is its guess, 1.2
    apart = solver.solve(other)
    assert solver_module.stats["built"] == before["built"] + 1
    assert ocp2._nlp_cache[2] is not other._nlp_cache[2]
    assert first.success and second.success and apart.success
    # the tighter control bound costs more effort: the shared solver did solve the new constants
    assert second.objective > first.objective + 1e-3
    assert second.objective == pytest.approx(apart.objective, rel=1e-7)
    assert second.durations[0] == pytest.approx(apart.durations[0], rel=1e-6)
    with pytest.raises(ValueError, match="scale must be > 0"):
        Free(0.0, 1.0, 0.5, scale=0.0)


def test_a_duration_bounded_again_is_solved_in_its_new_bounds_by_the_same_nlp():
    """Phase.bound_duration after a solve: the same transcription and IPOPT instance (no build) solve
    within the new bounds, and the old bounds solve as before.  Minimum time 0 -> 1 at rest with
    |u| <= 1 takes 2 s; held to at least 3 s the bound is active (T = 3)."""
    ocp = min_time_free_control(20)
    ph = ocp.phases[0]
    solver = IpoptSolver()
    free = solver.solve(ocp)
    assert free.success and free.objective == pytest.approx(2.0, rel=1e-4)
    built = ocp._nlp_cache
    ph.bound_duration(3.0, 10.0)
    held = solver.solve(ocp, guess=free)
    assert ocp._nlp_cache is built
    assert held.success and held.objective == pytest.approx(3.0, abs=1e-6)
    ph.bound_duration(0.1, 10.0)
    again = solver.solve(ocp, guess=held)
    assert ocp._nlp_cache is built
    assert again.success and again.objective == pytest.approx(free.objective, rel=1e-6)
    with pytest.raises(ValueError, match="lower <= upper"):
        ph.bound_duration(0.5, 0.4)
    fixed = OptimalControlProblem("fixed")
    with pytest.raises(ValueError, match="fixed"):
        fixed.add_phase(1.0, 2, "radau3").bound_duration(0.5, 1.5)


def test_any_problem_name_solves():
    """A problem name with characters CasADi does not allow in function names ('117.5 rpm')."""
    ocp = bang_bang()
    ocp.name = "sprint 117.5rpm, try #2"
    sol = IpoptSolver().solve(ocp)
    assert sol.success and sol.objective == pytest.approx(2.0, abs=1e-6)


def test_single_phase_free_control_matches_bang_bang():
    sol = IpoptSolver().solve(min_time_free_control(40))
    assert sol.success
    assert sol.objective == pytest.approx(2.0, rel=1e-4)


def test_periodic_problem_recovers_the_periodic_solution():
    """dx/dt = -x + sin t + u, periodic over 2 pi, min int u^2: u = 0, x = (sin t - cos t)/2."""
    ocp = OptimalControlProblem("periodic")
    ph = ocp.add_phase(2 * np.pi, 30, "radau3")
    x = ph.state("x")
    u = ph.control("u")
    ph.dynamics({x: -x + ca.sin(ph.time) + u})
    ocp.periodic()
    ocp.minimize(ph.integral(u ** 2))
    sol = IpoptSolver().solve(ocp)
    assert sol.success
    t, xv = sol.sample(x, grid="state")
    assert np.max(np.abs(xv - (np.sin(t) - np.cos(t)) / 2)) < 1e-5
    assert sol.value(ph.final(x) - ph.initial(x)) == pytest.approx(0.0, abs=1e-9)


def test_free_parameter_and_constant():
    """Choose k so that x(1) = target for dx/dt = -k x, x(0) = 1: k = -ln(target)."""
    ocp = OptimalControlProblem("parameter")
    k = ocp.parameter("k", 0, 10, guess=1.0)
    target = ocp.constant("target", 0.5)
    ph = ocp.add_phase(1.0, 10, "legendre3")
    x = ph.state("x", initial=1.0)
    ph.dynamics({x: -k * x})
    ocp.constraint(ph.final(x) - target)
    ocp.minimize(0)
    solver = IpoptSolver()
    sol = solver.solve(ocp)
    assert sol.success and sol.parameter("k") == pytest.approx(np.log(2), rel=1e-9)
    ocp.set_constant("target", 0.25)  # no rebuild: the constant is an NLP parameter
    sol2 = solver.solve(ocp, guess=sol)
    assert sol2.parameter("k") == pytest.approx(np.log(4), rel=1e-9)


def test_guess_from_function_and_previous_solution():
    ocp = OptimalControlProblem("guess")
    ph = ocp.add_phase(1.0, 10)
    x = ph.state("x", initial=0.0, guess=lambda t: t)
    u = ph.control("u", guess=1.0)
    ph.dynamics({x: u})
    ocp.minimize(ph.integral((x - 1) ** 2 + 0.1 * u ** 2))
    tr_guess = ocp  # build and check that the guess lands on the nodes
    sol = IpoptSolver().solve(tr_guess)
    w0 = ocp._transcription.initial_guess()
    t_state = ocp._transcription.layouts[0].state_grid
    start, rows, cols, sc = ocp._transcription.blocks[(0, "x")]
    assert np.allclose(w0[start:start + cols], t_state)
    # re-solving from the optimum converges at once
    sol2 = IpoptSolver().solve(ocp, guess=sol)
    assert sol2.success and sol2.iterations <= 2
    assert sol2.objective == pytest.approx(sol.objective, rel=1e-10)


def test_at_times_takes_a_boundary_from_the_phase_that_owns_it():
    """An algebraic that jumps where two phases meet: at the boundary, at_times gives the ending
    phase's last node (Radau has no algebraic node at a phase start); a state, the next phase's
    start; inside a phase, that phase's own interpolation."""
    ocp = OptimalControlProblem("jump")
    phases = []
    for k, level in enumerate((1.0, -1.0)):
        ph = ocp.add_phase(0.5, 4, "radau3", name=f"p{k}")
        x = ph.state("x", initial=0.0) if k == 0 else ph.state("x")
        z = ph.algebraic("z")
        ph.dynamics({x: z})
        ph.path_constraint(z - level - ph.time)
        phases.append(ph)
    ocp.minimize(phases[-1].integral(z ** 2))  # z is fixed by the path constraints
    sol = IpoptSolver().solve(ocp)
    assert sol.success
    assert sol.at_times("z", [0.5]) == pytest.approx([1.5], abs=1e-8)
    assert sol.at_times("x", [0.5]) == pytest.approx(sol.phases[1].interpolate("x", [0.5]), abs=1e-12)
    t = np.array([0.1, 0.3, 0.7, 0.95])
    z = sol.at_times("z", t)
    assert z == pytest.approx(np.where(t < 0.5, 1.0, -1.0) + t, abs=1e-8)


def test_one_guess_value_fills_a_vector_variable():
    ocp = OptimalControlProblem("vector_guess")
    ph = ocp.add_phase(1.0, 5)
    x = ph.state("x", size=3, guess=0.25)
    u = ph.control("u", size=3, guess=[0.1, 0.2, 0.3])
    ph.dynamics([(x, u)])
    ocp.minimize(ph.integral(ca.sumsqr(u)))
    from ocp.transcription import Transcription

    tr = Transcription(ocp, "SX")
    w0 = tr.initial_guess()
    start, rows, cols, sc = tr.blocks[(0, "x")]
    assert np.all(w0[start:start + rows * cols] == 0.25)
    start, rows, cols, sc = tr.blocks[(0, "u")]
    assert np.allclose(w0[start:start + rows * cols].reshape(cols, rows), [0.1, 0.2, 0.3])


def test_failed_solve_is_sealed():
    ocp = OptimalControlProblem("infeasible")
    ph = ocp.add_phase(1.0, 10)
    x = ph.state("x", initial=0.0, final=5.0)
    u = ph.control("u", -1, 1)
    ph.dynamics({x: u})
    ocp.minimize(ph.integral(u ** 2))
    sol = IpoptSolver().solve(ocp)
    assert not sol.success
    assert "Infeasible" in sol.status
    with pytest.raises(SolveFailedError, match="Infeasible"):
        sol.objective
    with pytest.raises(SolveFailedError):
        sol.to_dataframe()
    assert sol.unseal().phase(0).interpolate("x", 0.5) is not None


def test_iteration_limit_is_a_failure():
    sol = IpoptSolver(max_iter=1).solve(bang_bang())
    assert not sol.success and sol.status == "Maximum_Iterations_Exceeded"


def test_a_feasible_point_is_not_an_optimum():
    # CasADi reports IPOPT's Feasible_Point_Found with stats["success"] True (seen in the sprint's
    # rebalance); the Solution must not: sealed, not a success, but marked feasible
    ocp = bang_bang()
    solver = IpoptSolver()
    solved = solver.solve(ocp)
    assert solved.success and solved.feasible
    tr, _, _, _ = solver.build(ocp)
    stats = dict(solved.stats, success=True, return_status="Feasible_Point_Found")
    sol = Solution(ocp, tr, solved.nlp_vector, stats, solved.objective, tr.constant_values())
    assert not sol.success and sol.feasible and sol.sealed
    with pytest.raises(SolveFailedError, match="Feasible_Point_Found"):
        sol.objective
    assert sol.unseal().objective == pytest.approx(solved.objective)


def test_sample_any_expression_and_dataframe():
    ocp = bang_bang()
    sol = IpoptSolver().solve(ocp)
    brake = ocp.phases[1]
    x, v = brake.variable("x").symbol, brake.variable("v").symbol
    grid = np.linspace(1.0, 2.0, 11)
    t, energy = sol.sample(0.5 * v ** 2 + x, phase="brake", grid=grid)
    # exact: v = 2 - t, x = 1 - (2 - t)^2 / 2 -> energy = 1 on the whole braking phase
    assert np.allclose(energy, 1.0, atol=1e-8)
    df = sol.to_dataframe()
    assert {"time", "phase", "x", "v"} <= set(df.columns)
    assert set(df.phase) == {"accelerate", "brake"}


def test_bad_problem_definitions_fail_clearly():
    ocp = OptimalControlProblem()
    with pytest.raises(ValueError, match="duration must be > 0"):
        ocp.add_phase(-1.0)
    ph = ocp.add_phase(1.0)
    ph.state("x")
    with pytest.raises(ValueError, match="no dynamics"):
        ocp.minimize(0)
        IpoptSolver().solve(ocp)
    with pytest.raises(ValueError, match="already exists"):
        ph.state("x")
    with pytest.raises(ValueError, match="unknown transcription"):
        ocp.add_phase(1.0, scheme="euler")


def _tracking_problem():
    """min integral (x - r(t))^2 + 1e-6 u^2 with x' = u: the optimum follows the signal r."""
    ocp = OptimalControlProblem("track")
    ph = ocp.add_phase(2.0, 40, "radau3")
    x = ph.state("x", -5, 5)
    u = ph.control("u", -20, 20)
    r = ph.signal("reference", np.sin)
    ph.dynamics({x: u})
    ocp.minimize(ph.integral((x - r) ** 2 + 1e-6 * u ** 2))
    return ocp, ph, x, r


@pytest.mark.parametrize("symbolic", ["SX", "MX"])
def test_signal_and_bounds_change_without_rebuilding(symbolic):
    ocp, ph, x, r = _tracking_problem()
    solver = IpoptSolver(symbolic=symbolic)
    first = solver.solve(ocp)
    t = np.linspace(0.1, 1.9, 7)
    assert first.interpolate("x", t) == pytest.approx(np.sin(t), abs=1e-3)
    built = ocp._nlp_cache[2]
    ph.set_signal("reference", lambda tt: 2 * np.cos(tt))
    ph.set_bounds("x", upper=1.5)
    second = solver.solve(ocp)
    assert ocp._nlp_cache[2] is built  # same compiled NLP
    assert second.interpolate("x", t) == pytest.approx(np.minimum(2 * np.cos(t), 1.5), abs=2e-2)
    assert second.phases[0].nodes("x")[1].max() <= 1.5 + 1e-6  # IPOPT relaxes bounds by ~1e-8
    # each solution keeps the signal its solve saw
    _, err_first = first.sample(x - r)
    _, err_second = second.sample(x - r)
    assert np.abs(err_first).max() < 1e-3
    assert np.abs(err_second[second.phases[0].control_time > 0.9]).max() < 1e-2


def test_signal_needs_fixed_node_times_and_good_values():
    ocp = OptimalControlProblem("free_time_signal")
    ph = ocp.add_phase(Free(0.5, 2.0, 1.0), 10, "radau3")
    x = ph.state("x")
    r = ph.signal("reference", np.sin)
    ph.dynamics({x: r})
    ocp.minimize(ph.duration)
    with pytest.raises(ValueError, match="signals need a fixed start time"):
        IpoptSolver().solve(ocp)
    ocp, ph, *_ = _tracking_problem()
    ph.set_signal("reference", lambda tt: np.full(np.size(tt), np.nan))
    with pytest.raises(ValueError, match="signal 'reference'.*NaN"):
        IpoptSolver().solve(ocp)
    with pytest.raises(KeyError, match="no signal 'ref'"):
        ph.set_signal("ref", np.cos)
    with pytest.raises(ValueError, match="lower bound exceeds upper"):
        ph.set_bounds("x", lower=2.0, upper=1.0)


@pytest.mark.parametrize("symbolic", ["SX", "MX"])
def test_chained_free_durations_keep_the_hessian_sparse(symbolic):
    """Each phase's node times depend on its own (lifted) start time and duration only, so the
    Hessian of the Lagrangian has no entry between phase 0's duration and phase 2's states
    (without lifting every later node depends on every earlier duration)."""
    from ocp.transcription import Transcription
    ocp = OptimalControlProblem("chain")
    phases, xs = [], []
    for k in range(3):
        ph = ocp.add_phase(Free(0.1, 2.0, 0.5), 3, "radau3", name=f"p{k}")
        x = ph.state("x", initial=1.0 if k == 0 else None)
        ph.dynamics({x: -ph.time * x})  # time-varying: node times enter nonlinearly
        phases.append(ph)
        xs.append(x)
    ocp.constraint(sum(ph.duration for ph in phases) - 1.5)
    ocp.minimize(-phases[-1].final(xs[-1]))
    tr = Transcription(ocp, symbolic)
    lam = tr.X.sym("lam", tr.g.shape[0])
    H = ca.Function("H", [tr.w, lam], [ca.hessian(tr.f + ca.dot(lam, tr.g), tr.w)[0]])
    sp = H.sparsity_out(0)
    t0_col = tr.blocks[("T", 0)][0]
    start, rows, cols, _ = tr.blocks[(2, "x")]
    coupled = [sp.has_nz(t0_col, j) for j in range(start, start + rows * cols)]
    assert not any(coupled)
    own = tr.blocks[("T", 2)][0]
    assert any(sp.has_nz(own, j) for j in range(start, start + rows * cols))
    sol = IpoptSolver(symbolic=symbolic).solve(ocp)
    assert sol.success
    assert sol.phase("p1").start_time == pytest.approx(sol.durations[0], abs=1e-9)


def test_restart_from_a_stored_vector_and_multipliers():
    """An optimum's NLP vector (and multipliers, warm start) start the same problem at the optimum;
    vectors or multipliers of another size are refused."""
    ocp = bang_bang()
    sol = IpoptSolver().solve(ocp)
    again = IpoptSolver().solve(ocp, guess=sol.nlp_vector)
    assert again.success and again.objective == pytest.approx(2.0, abs=1e-6)
    warm = IpoptSolver(warm_start=True, mu_strategy="monotone", options={"mu_init": 1e-9})
    hot = warm.solve(ocp, guess=sol.nlp_vector, multipliers=sol.multipliers)
    assert hot.success and hot.iterations <= 3
    with pytest.raises(ValueError, match="stored NLP vector"):
        IpoptSolver().solve(ocp, guess=sol.nlp_vector[:-1])
    with pytest.raises(ValueError, match="multipliers"):
        warm.solve(ocp, guess=sol.nlp_vector, multipliers=(sol.multipliers[0][:-1], sol.multipliers[1]))
    assert warm.accepts(ocp, sol.multipliers) and not warm.accepts(ocp, (sol.multipliers[0][:-1], sol.multipliers[1]))


def test_lagrangian_gradient_is_the_sensitivity_of_the_optimum():
    """Rest-to-rest unit move of a double integrator, min int u^2, duration T <= 1.5 (active):
    J*(T) = 12/T^3, so by the envelope theorem dL/dT at the optimum is dJ*/dT = -36/T^4, and it is
    minus the duration's bound multiplier (KKT).  A rebuilt problem has the same layout, a finer
    mesh does not."""
    def build(intervals=10):
        ocp, ph, u = rest_to_rest("min_energy", Free(0.5, 1.5, 1.0), intervals, 100.0)
        ocp.minimize(ph.integral(u ** 2))
        return ocp

    ocp = build()
    sol = IpoptSolver(tol=1e-10).solve(ocp)
    assert sol.success and sol.durations[0] == pytest.approx(1.5, abs=1e-6)
    tr = sol.transcription
    grad = tr.lagrangian_gradient(sol.nlp_vector * tr.variable_scales(), sol.multipliers[1])
    i = tr.duration_index(0)
    assert grad[i] == pytest.approx(-36 / 1.5 ** 4, rel=1e-3)
    assert grad[i] == pytest.approx(-sol.multipliers[0][i] / tr.variable_scales()[i], rel=1e-6)
    free = np.ones(grad.size, bool)
    free[i] = False
    interior = free & (np.abs(sol.multipliers[0]) < 1e-9)
    assert np.max(np.abs(grad[interior])) < 1e-6
    from ocp import Transcription
    assert tr.same_layout(Transcription(build(), "MX")) and not tr.same_layout(Transcription(build(12), "MX"))
    with pytest.raises(ValueError, match="fixed duration"):
        Transcription(fixed_duration_problem(), "MX").duration_index(0)


def fixed_duration_problem():
    ocp = OptimalControlProblem("fixed")
    ph = ocp.add_phase(1.0, 4, "radau3")
    x = ph.state("x", initial=0.0)
    ph.dynamics({x: 1.0})
    ocp.minimize(ph.final(x))
    return ocp


def test_constraint_violation_measures_how_consistent_a_guess_is():
    """x'' = 1 from rest over 1 s: the exact trajectory (x = t^2/2, which Radau collocation
    reproduces) violates nothing; the velocity off by 0.1 violates the dynamics; a path bound x <=
    0.25 is violated by exactly x(1) - 0.25 = 0.25 where the trajectory ends."""
    def build(bound=None):
        ocp = OptimalControlProblem("constant_acceleration")
        ph = ocp.add_phase(1.0, 5, "radau3")
        x = ph.state("x", initial=0.0, guess=lambda t: 0.5 * t ** 2)
        v = ph.state("v", initial=0.0, guess=lambda t: t)
        ph.dynamics({x: v, v: 1.0})
        if bound is not None:
            ph.path_constraint(x, upper=bound)
        ocp.minimize(ph.final(x))
        return ocp

    from ocp import Transcription
    tr = Transcription(build(), "MX")
    assert tr.constraint_violation(tr.initial_guess()) < 1e-12
    ocp = build()
    ocp.phases[0].set_guess("v", lambda t: t + 0.1)
    tr = Transcription(ocp, "MX")
    assert tr.constraint_violation(tr.initial_guess()) > 1e-2
    ocp = build(bound=0.25)
    tr = Transcription(ocp, "MX")
    assert tr.constraint_violation(tr.initial_guess()) == pytest.approx(0.25, rel=1e-9)
