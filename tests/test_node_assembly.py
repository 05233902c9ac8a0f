"""The node-by-node Hessian and Jacobian (ocp.hessian) against CasADi's own, entry by entry."""
import casadi as ca
import numpy as np
import pytest

from ocp import Free, IpoptSolver, OptimalControlProblem
from ocp.hessian import NodeAssembly
from ocp.solver import structure_key
from ocp.transcription import Transcription


def _compare(ocp, symbolic="MX", seed=0, spread=0.1):
    tr = Transcription(ocp, symbolic)
    na = NodeAssembly(tr)
    assert na.applies
    H, J, G = na.hessian(), na.jacobian(), na.gradient()
    G_ref = ca.Function("G_ref", [tr.w, tr.constants_mx], [tr.f, ca.gradient(tr.f, tr.w)])
    lf, lg = tr.X.sym("lf"), tr.X.sym("lg", tr.lbg.size)
    L = lf * tr.f + ca.dot(lg, tr.g)
    H_ref = ca.Function("H_ref", [tr.w, tr.constants_mx, lf, lg], [ca.triu(ca.hessian(L, tr.w)[0])])
    J_ref = ca.Function("J_ref", [tr.w, tr.constants_mx], [tr.g, ca.jacobian(tr.g, tr.w)])
    rng = np.random.default_rng(seed)
    w0 = tr.initial_guess(None)
    p = tr.constant_values()
    for _ in range(2):
        x = w0 + spread * rng.standard_normal(w0.size)
        lam = rng.standard_normal(tr.lbg.size)
        sigma = rng.uniform(0.5, 2.0)
        a, b = ca.DM(H(x, p, sigma, lam)), ca.DM(H_ref(x, p, sigma, lam))
        assert np.all(np.isfinite(a.nonzeros())), "the test point is outside the model's domain"
        assert a.sparsity() == b.sparsity()
        assert float(ca.norm_inf(a - b)) <= 1e-10 * (1 + float(ca.norm_inf(b)))
        (g1, a), (g2, b) = J(x, p), J_ref(x, p)
        a, b = ca.DM(a), ca.DM(b)
        assert a.sparsity() == b.sparsity()
        assert float(ca.norm_inf(a - b)) <= 1e-10 * (1 + float(ca.norm_inf(b)))
        assert float(ca.norm_inf(ca.DM(g1) - ca.DM(g2))) <= 1e-12 * (1 + float(ca.norm_inf(ca.DM(g2))))
        _forward_mode_check(tr, H, J, x, p, sigma, lam, rng)
        f1, g1 = G(x, p)
        f2, g2 = G_ref(x, p)
        assert float(f1) == pytest.approx(float(f2), rel=1e-12, abs=1e-14)
        assert float(ca.norm_inf(ca.DM(g1) - ca.DM(g2))) <= 1e-10 * (1 + float(ca.norm_inf(ca.DM(g2))))
    return tr


def _forward_mode_check(tr, H, J, x, p, sigma, lam, rng):
    """Independent of CasADi's Jacobians (one got a broadcast sum wrong, see Transcription): J v
    against a forward directional derivative, H v against central differences of the Lagrangian's
    gradient sigma grad f + J' lam."""
    nw = tr.w.numel()
    v = rng.standard_normal(nw)
    Jv = ca.Function("Jv", [tr.w, tr.constants_mx], [ca.jtimes(tr.g, tr.w, ca.DM(v))])(x, p)
    Ja = ca.DM(J(x, p)[1])
    assert float(ca.norm_inf(ca.mtimes(Ja, ca.DM(v)) - Jv)) <= 1e-9 * (1 + float(ca.norm_inf(Jv)))
    grad_f = ca.Function("grad_f", [tr.w, tr.constants_mx], [ca.gradient(tr.f, tr.w)])

    def grad_l(xx):
        return sigma * np.ravel(grad_f(xx, p)) + np.ravel(ca.mtimes(ca.DM(J(xx, p)[1]).T, ca.DM(lam)))
    eps = 1e-6
    Hv_fd = (grad_l(x + eps * v) - grad_l(x - eps * v)) / (2 * eps)
    Hu = ca.DM(H(x, p, sigma, lam))
    Hfull = Hu + Hu.T - ca.diag(ca.diag(Hu))
    Hv = np.ravel(ca.mtimes(Hfull, ca.DM(v)))
    assert np.max(np.abs(Hv - Hv_fd)) <= 1e-5 * (1 + np.max(np.abs(Hv)))


def _two_phase(scheme="radau3", lift=True, quadratic_objective=False):
    """Everything the assembly handles: a free start time and free durations, a parameter, a
    constant, a signal-free time-dependent rate, a piecewise-constant and a node control, an
    algebraic, path constraints, integrals in the objective and in a boundary constraint."""
    ocp = OptimalControlProblem("two_phase", start_time=Free(-0.2, 0.2, 0.05))
    k = ocp.parameter("k", 0.1, 5.0, guess=1.3, scale=2.0)
    c = ocp.constant("c", 0.7)
    total = 0
    for i, (dur, n) in enumerate([(Free(0.2, 2.0, 0.8), 4), (Free(0.2, 2.0, 1.1), 3)]):
        ph = ocp.add_phase(dur, n, scheme, name=f"p{i}")
        x = ph.state("x", -5, 5, size=2, scale=[1.0, 3.0], guess=0.4)
        v = ph.state("v", -10, 10, guess=0.2)
        u = ph.control("u", -2, 2, guess=0.3, piecewise_constant=(i == 0 and scheme != "trapezoidal"))
        z = ph.algebraic("z", -10, 10, guess=0.5)
        t = ph.time
        ph.dynamics([(x, ca.vertcat(v, ca.sin(x[0]) * u - k * x[1] * ca.cos(t))), (v, z * u + c * ca.exp(0.1 * t))])
        ph.path_constraint(z - x[0] * x[1] - ca.sin(t * v), scale=2.0)
        ph.path_constraint(x[0] ** 2 + v ** 2, lower=0.0, upper=20.0)
        total = total + ph.integral(u ** 2 + x[1] * v * z + k * t)
        if i == 0:
            first, x_first = ph, x
    ocp.lift_phase_times = lift
    ocp.constraint(ocp.phases[0].duration + ocp.phases[1].duration - 1.9)
    ocp.constraint(first.final(x_first) - first.initial(x_first), lower=-1.0, upper=1.0)
    ocp.constraint(ocp.phases[1].integral(ca.sin(ph.time) * x[0]) * c + k ** 2, lower=-3.0, upper=3.0)
    obj = total * c + k ** 2 * first.duration
    ocp.minimize(obj + (total ** 2 if quadratic_objective else 0), scale=3.0)
    return ocp


@pytest.mark.parametrize("scheme", ["radau3", "legendre2", "radau1"])
@pytest.mark.parametrize("lift", [True, False])
def test_assembled_derivatives_match_casadi(scheme, lift):
    _compare(_two_phase(scheme, lift))


def test_assembled_derivatives_match_casadi_sx():
    _compare(_two_phase(), symbolic="SX")


def test_assembly_declines_what_it_does_not_cover():
    for ocp in (_two_phase(scheme="trapezoidal"), _two_phase(quadratic_objective=True)):
        assert not NodeAssembly(Transcription(ocp, "MX")).applies
    # and the solver then uses CasADi's derivatives: the problem still solves
    ocp = OptimalControlProblem("declined")
    ph = ocp.add_phase(1.0, 10, "trapezoidal")
    x = ph.state("x", -2, 2, initial=1.0, guess=1.0)
    u = ph.control("u", -3, 3)
    ph.dynamics({x: u})
    q = ph.integral(x ** 2 + u ** 2)
    ocp.minimize(q ** 2)
    sol = IpoptSolver().solve(ocp)
    assert sol.success


def test_assembled_and_casadi_derivatives_reach_the_same_optimum():
    ocp = OptimalControlProblem("min_energy")
    ph = ocp.add_phase(Free(0.5, 3.0, 1.0), 15, "radau3")
    x = ph.state("x", -5, 5, initial=0.0, final=1.0)
    v = ph.state("v", -5, 5, initial=0.0, final=0.0)
    u = ph.control("u", -4, 4)
    ph.dynamics({x: v, v: u - 0.3 * v * ca.fabs(v)})
    ocp.minimize(ph.integral(u ** 2) + ph.duration)
    a = IpoptSolver(assembled=True).solve(ocp)
    ocp._transcription = None
    b = IpoptSolver(assembled=False).solve(ocp)
    assert a.success and b.success
    assert a.objective == pytest.approx(b.objective, rel=1e-8)


def test_sprint_problems_assemble_exactly():
    from problems.sprint import IsokineticSprint, SprintSettings, sort_events

    prob = IsokineticSprint(SprintSettings(cadence_rpm=120.0, intervals=16))
    guess = prob.reference_guess()  # consistent states: the model's functions are defined there
    _compare(prob.build_free(guess, intervals=16, reserve_weight=1e-3), symbolic="SX", spread=1e-3)
    P, names = prob.period, prob.model.names
    events = sort_events([(P * ((i / 8 + 0.1 * j) % 1.0), i, 1 - 2 * j) for i in range(8) for j in (0, 1)], P)
    on_off = prob.build_on_off(events, guess=guess, intervals=16)
    on_off.lift_phase_times = False
    _compare(on_off, spread=1e-3)


def _forget_compiled_functions(monkeypatch):
    """What a new process knows: none of this one's node functions, derivatives or libraries."""
    from ocp import compiled, hessian, transcription
    for module, cache in ((compiled, "_loaded"), (compiled, "_of_function"), (hessian, "_derivatives"),
                          (hessian, "_derivatives_of"), (transcription, "_node_functions")):
        monkeypatch.setattr(module, cache, {})


def _fresh_compile_cache(monkeypatch, tmp_path):
    from ocp import compiled, hessian
    monkeypatch.setenv("CYCLINGOCP_COMPILE_CACHE", str(tmp_path))
    monkeypatch.setenv("CYCLINGOCP_COMPILE", "1")
    _forget_compiled_functions(monkeypatch)
    monkeypatch.setattr(compiled, "stats", dict.fromkeys(compiled.stats, 0))
    return compiled


def _held_phases():
    """Two phases of one model whose only difference is the value of a phase constant."""
    ocp = OptimalControlProblem("held", start_time=Free(-0.2, 0.2, 0.0))
    for i, (gain, dur) in enumerate([(1.0, 0.7), (-0.5, 1.2)]):
        ph = ocp.add_phase(Free(0.2, 2.0, dur), 4, "radau3", name=f"p{i}")
        x = ph.state("x", -5, 5, guess=0.3)
        v = ph.state("v", -5, 5, guess=0.1)
        z = ph.algebraic("z", -10, 10, guess=0.2)
        g = ph.constant("gain", gain)
        ph.dynamics([(x, v), (v, g * ca.sin(x) - z * v * ca.cos(ph.time))])
        ph.path_constraint(z - x * v - g)
        if i == 0:
            obj = ph.integral(v ** 2 + g * x * z)
        else:
            obj = obj + ph.integral(v ** 2 + g * x * z)
    ocp.constraint(ocp.phases[0].duration + ocp.phases[1].duration - 1.9)
    ocp.minimize(obj)
    return ocp


def test_compiled_node_functions_give_the_same_derivatives_and_compile_once(monkeypatch, tmp_path):
    compiled = _fresh_compile_cache(monkeypatch, tmp_path)
    tr = Transcription(_held_phases(), "MX")
    plain, comp = NodeAssembly(tr, compiled=False), NodeAssembly(tr, compiled=True)
    # the two phases differ only in a held value: one node Hessian and one Jacobian for both
    assert comp.phases[0]["hessian"] is comp.phases[1]["hessian"]
    assert compiled.stats["compiled"] == 3 and compiled.stats["failed"] == 0  # Hessian, Jacobian, integrand gradient
    assert comp.phases[0]["hessian"].class_name() == "External"
    rng = np.random.default_rng(1)
    x = tr.initial_guess(None) + 0.1 * rng.standard_normal(tr.w.numel())
    p, lam = tr.constant_values(), rng.standard_normal(tr.lbg.size)
    h0, h1 = ca.DM(plain.hessian()(x, p, 1.3, lam)), ca.DM(comp.hessian()(x, p, 1.3, lam))
    assert h0.sparsity() == h1.sparsity() and float(ca.norm_inf(h0 - h1)) <= 1e-12 * float(ca.norm_inf(h0))
    j0, j1 = ca.DM(plain.jacobian()(x, p)[1]), ca.DM(comp.jacobian()(x, p)[1])
    assert float(ca.norm_inf(j0 - j1)) <= 1e-12 * float(ca.norm_inf(j0))
    # the same code in another transcription (another process: from the disk) is not compiled again
    _forget_compiled_functions(monkeypatch)
    NodeAssembly(Transcription(_held_phases(), "MX"), compiled=True)
    assert compiled.stats["compiled"] == 3 and compiled.stats["loaded_from_disk"] == 3


def test_the_compile_cache_keeps_to_its_size_dropping_the_libraries_used_longest_ago(monkeypatch, tmp_path):
    """ocp.compiled.prune: the oldest libraries go until the rest fit, a library whose key another
    process holds stays; a compilation prunes the folder to CYCLINGOCP_COMPILE_CACHE_MB and a load
    from the disk marks its library as used now."""
    import fcntl
    import os

    from ocp.compiled import prune

    for k, name in enumerate(("node_hessian_aaa", "node_jacobian_bbb", "rhs_ccc", "forward_ddd")):
        lib = tmp_path / f"{name}.so"
        lib.write_bytes(b"x" * 1000)
        os.utime(lib, (1000.0 + k, 1000.0 + k))
    (tmp_path / "aaa.lock").write_text("")
    with open(tmp_path / "aaa.lock") as held:  # (flock: another open file is another holder)
        fcntl.flock(held, fcntl.LOCK_EX)
        assert prune(tmp_path, 2500) == ["node_jacobian_bbb.so", "rhs_ccc.so"]
    assert sorted(p.name for p in tmp_path.glob("*.so")) == ["forward_ddd.so", "node_hessian_aaa.so"]
    assert prune(tmp_path, 2500) == [] and prune(tmp_path, 1000) == ["node_hessian_aaa.so"]

    compiled = _fresh_compile_cache(monkeypatch, tmp_path)
    monkeypatch.setenv("CYCLINGOCP_COMPILE_CACHE_MB", str(1500 / 2 ** 20))
    NodeAssembly(Transcription(_held_phases(), "MX"), compiled=True)
    assert compiled.stats["compiled"] == 3
    # each new library pruned the folder: the old one and every new one but the last went (each > 1500 B)
    assert [p.name.rsplit("_", 1)[0] for p in tmp_path.glob("*.so")] == ["node_integrand_gradient"]
    last = next(tmp_path.glob("*.so"))
    os.utime(last, (1000.0, 1000.0))
    _forget_compiled_functions(monkeypatch)
    NodeAssembly(Transcription(_held_phases(), "MX"), compiled=True)
    assert last.exists() and last.stat().st_mtime > 1e9  # loaded from the disk: used now


def test_a_failing_compiler_falls_back_to_casadi_with_a_warning(monkeypatch, tmp_path):
    compiled = _fresh_compile_cache(monkeypatch, tmp_path)
    monkeypatch.setattr(compiled, "COMPILER", "false")  # exits 1 without a word
    with pytest.warns(UserWarning, match="compiling CasADi function 'node_hessian' with false failed"):
        na = NodeAssembly(Transcription(_held_phases(), "MX"), compiled=True)
    assert na.phases[0]["hessian"].class_name() != "External"
    sol = IpoptSolver(compiled=True).solve(_held_phases())
    ref = IpoptSolver(compiled=False).solve(_held_phases())
    assert sol.success and sol.objective == pytest.approx(ref.objective, rel=1e-9)


def test_phase_constants_are_values_of_their_phase(monkeypatch, tmp_path):
    _fresh_compile_cache(monkeypatch, tmp_path)
    ocp = _held_phases()
    sol = IpoptSolver(compiled=True).solve(ocp)
    assert sol.success
    # the value at every node of its own phase; changed without a rebuild, it changes the optimum
    tr = ocp._transcription
    p = tr.constant_values()
    assert sorted(set(np.round(p, 12))) == [-0.5, 1.0] and p.size == sum(len(lay.control_grid) for lay in tr.layouts)
    ocp.phases[1].set_signal("gain", 0.25)
    assert sorted(set(np.round(tr.constant_values(), 12))) == [0.25, 1.0]
    other = IpoptSolver(compiled=True).solve(ocp)
    assert other.success and abs(other.objective - sol.objective) > 1e-6
    with pytest.raises(ValueError, match="constant 'gain' needs 1 value"):
        ocp.phases[0].set_signal("gain", [1.0, 2.0])


def test_sprint_phases_cadences_and_hatze_rates_share_one_node_function():
    """Crank speed and Hatze's rate constant m are NLP parameters, not constants of the node
    function: every phase, cadence and step of the Hatze-rate homotopy shares one (compiled once)."""
    from problems.sprint import IsokineticSprint, SprintSettings, sort_events

    hessians, constants = set(), []
    for rpm, m in ((110.0, None), (130.0, None), (130.0, 45.0)):
        prob = IsokineticSprint(SprintSettings(cadence_rpm=rpm, intervals=16))
        prob = prob.with_hatze_rate(m) if m else prob
        P = prob.period
        events = sort_events([(P * ((i / 8 + 0.1 * j) % 1.0), i, 1 - 2 * j) for i in range(8) for j in (0, 1)], P)
        tr = Transcription(prob.build_on_off(events, guess=prob.reference_guess(), intervals=16), "MX")
        na = NodeAssembly(tr, compiled=False)
        hessians |= {id(ph["hessian"]) for ph in na.phases}
        constants.append(tr.constants_of(tr.constant_values()))
    assert len(hessians) == 1
    m0 = IsokineticSprint(SprintSettings()).model.muscles.activation_dynamics.m
    assert [float(c["hatze_m"][0]) for c in constants] == [m0, m0, 45.0]
    assert constants[0]["crank_speed"][0] < constants[1]["crank_speed"][0]


def test_compiled_ahead_serves_other_cadences_and_hatze_rates(monkeypatch, tmp_path):
    """What a sweep's warm-up compiles (IsokineticSprint.compile_ahead) is what a later build of
    the same formulation at another cadence and Hatze rate, in another process, needs: it
    compiles nothing (loads from the disk cache)."""
    from problems.sprint import IsokineticSprint, SprintSettings, sort_events

    compiled = _fresh_compile_cache(monkeypatch, tmp_path)
    stats = IsokineticSprint(SprintSettings(cadence_rpm=120.0)).compile_ahead("on_off")
    assert stats["compiled"] >= 3  # node function, Hessian, Jacobian (and gradient)
    _forget_compiled_functions(monkeypatch)  # as another process: only the disk cache is shared
    before = dict(compiled.stats)
    prob = IsokineticSprint(SprintSettings(cadence_rpm=133.0, intervals=16)).with_hatze_rate(40.0)
    P = prob.period
    events = [(P * (i / 8 + 0.3 * j), i, 1 - 2 * j) for i in range(8) for j in (0, 1)]
    prob.warm_solver.build(prob.build_on_off(sort_events(events, P), guess=prob.reference_guess(cycles=1)))
    assert compiled.stats["compiled"] == before["compiled"]
    assert compiled.stats["loaded_from_disk"] - before["loaded_from_disk"] == stats["compiled"]
    # the free-STIM bound: compiled ahead on one phase, built later on an optimum's phases
    IsokineticSprint(SprintSettings(cadence_rpm=120.0)).compile_ahead("free_bound")
    _forget_compiled_functions(monkeypatch)
    before = dict(compiled.stats)
    bound = prob._free_bound_problem(0.01, [(0.3 * P, 10, np.zeros(8)), (0.7 * P, 6, np.ones(8))], 500.0,
                                     guess=prob.reference_guess(cycles=1))
    prob.bound_solver.build(bound)
    assert compiled.stats["compiled"] == before["compiled"] and compiled.stats["loaded_from_disk"] > before["loaded_from_disk"]
    with pytest.raises(ValueError, match="formulation"):
        prob.compile_ahead("bound")


def test_a_compiled_solve_reaches_the_uncompiled_optimum_through_a_compiled_copy(monkeypatch, tmp_path):
    _fresh_compile_cache(monkeypatch, tmp_path)
    a, b = _held_phases(), _held_phases()
    sa, sb = IpoptSolver(compiled=True).solve(a), IpoptSolver(compiled=False).solve(b)
    assert sa.success and sb.success
    assert sa.objective == pytest.approx(sb.objective, rel=1e-9)
    # IPOPT's f and g came from the copy with compiled node functions, its derivatives from the assembly
    tr = a._transcription
    assert tr.node_assembly[3] is not tr.nlp
    # uncompiled: IPOPT's f and g are the plain transcription's (of b, or of a problem of the same
    # structure solved before in this process, whose built solver b shares)
    assert structure_key(b._transcription.node_assembly[3]) == structure_key(b._transcription.nlp)
