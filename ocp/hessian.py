"""The exact Hessian of a transcription's Lagrangian and the Jacobian of its constraints,
assembled node by node.

Every nonlinear term of a collocation NLP sits at one control node: the dynamics (times the
multipliers of its collocation rows and h = T/N), the path constraints and the integrands (times
the derivative of the objective and boundary constraints with respect to each integral).  Each
node's inputs (its time, the phase duration, states, controls, algebraics, parameters) are linear
in the NLP variables, so the Hessian is the sum over nodes of A_n' H_n A_n: H_n from one small
symbolic Hessian per phase, evaluated on all nodes with ``Function.map``, A_n constant (likewise
the Jacobian, J_n A_n plus the constant rows).  CasADi's own derivatives of the whole NLP cost a
4 M-instruction SX graph to build (7-10 s for a sprint cycle) or, in MX, a coloured sweep over
every mapped call per evaluation (on/off sprint, 16 phases with chained times: 164 ms per Hessian
against 27 ms assembled).

Not covered (``NodeAssembly.applies`` is False and the caller uses CasADi's): schemes other than
collocation, node inputs that depend on NLP parameters, and objectives or boundary constraints
with a nonzero second derivative in an integral (their Hessian couples every node with every node).
"""
from __future__ import annotations

import hashlib

import casadi as ca
import numpy as np
import scipy.sparse as sps

from .compiled import compiled, compiled_source, remember


def _linear_map(expr, w, p):
    """(A, B, c) with expr = A w + B p + c (scipy CSR, CSR, array), or None if expr is not linear.
    ``expr`` may be a list of column vectors: they are stacked, each differentiated apart (one
    Function for all: one per block was 0.6 s of a 2 s sprint build; a Jacobian of the stack
    rounds some coefficients otherwise, and IPOPT's paths feel such last bits)."""
    blocks = list(expr) if isinstance(expr, (list, tuple)) else [expr]
    expr = ca.vertcat(*blocks)
    jw, jp = ca.vertcat(*[ca.jacobian(b, w) for b in blocks]), ca.vertcat(*[ca.jacobian(b, p) for b in blocks])
    f = ca.Function("linear_map", [w, p], [expr, jw, jp])
    nw, n_p = w.numel(), p.numel()
    c, A, B = f(np.zeros(nw), np.zeros(n_p))
    rng = np.random.default_rng(0)
    w1, p1 = rng.standard_normal(nw), rng.standard_normal(n_p)
    e1, A1, B1 = f(w1, p1)
    A, B = _csr(A), _csr(B)
    c = np.array(c.full()).ravel()
    if (abs(_csr(A1) - A).sum() > 1e-12 * (1 + abs(A).sum()) or abs(_csr(B1) - B).sum() > 1e-12 * (1 + abs(B).sum())
            or not np.allclose(np.array(e1.full()).ravel(), A @ w1 + B @ p1 + c, rtol=1e-10, atol=1e-10)):
        return None
    return A, B, c


def _csr(m):
    rows, cols = m.sparsity().get_triplet()
    return sps.csr_matrix((np.array(m.nonzeros(), float), (rows, cols)), shape=m.shape)


def _to_dm(m):
    m = sps.csc_matrix(m)
    m.sort_indices()
    return ca.DM(ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist()), m.data.tolist())


def _expand(A, rows):
    """For each k, every nonzero of row ``rows[k]`` of A: (k, column, value)."""
    n = np.diff(A.indptr)[rows]
    k = np.repeat(np.arange(len(rows)), n)
    pos = A.indptr[rows][k] + np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    return k, A.indices[pos], A.data[pos]


def _pairs(A, rows_a, rows_b):
    """For each k: every (i, j, A[rows_a[k], i] A[rows_b[k], j]); returns (k, i, j, coefficient)."""
    na, nb = np.diff(A.indptr)[rows_a], np.diff(A.indptr)[rows_b]
    count = na * nb
    k = np.repeat(np.arange(len(rows_a)), count)
    o = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    pa = A.indptr[rows_a][k] + o // np.maximum(nb[k], 1)
    pb = A.indptr[rows_b][k] + o % np.maximum(nb[k], 1)
    return k, A.indices[pa], A.indices[pb], A.data[pa] * A.data[pb]


def _scatter(keys, cols, coefs, n_rows, n_cols, n_h):
    """(sparsity, M): the matrix whose entry keys (row + n_rows col) get M @ h."""
    uniq, where = np.unique(keys, return_inverse=True)
    M = sps.csr_matrix((coefs, (where, cols)), shape=(len(uniq), n_h))
    ii, jj = uniq % n_rows, uniq // n_rows
    colind = np.concatenate([[0], np.cumsum(np.bincount(jj, minlength=n_cols))]).astype(int)
    return ca.Sparsity(n_rows, n_cols, colind.tolist(), ii.astype(int).tolist()), _to_dm(M)


class NodeAssembly:
    """What the assembly needs of a transcription, computed once: per phase the node inputs as
    linear maps of the NLP variables, the multipliers' rows, and symbolic node derivatives."""

    def __init__(self, tr, compiled=False, values=None):
        """``values``: a transcription of the same NLP (same variables and rows) whose f and g the
        gradient and Jacobian functions return, e.g. one with compiled node functions."""
        self.tr = tr
        self.values = values or tr
        self.applies = False
        self.compiled = bool(compiled)  # node functions as compiled C (ocp.compiled)
        ocp = tr.ocp
        w, p = tr.w, tr.constants_mx
        self.nw, self.n_p, self.ng = w.numel(), p.numel(), tr.lbg.size
        # boundary Lagrangian lam_f f + lam_b' g_b on the placeholders b
        syms = tr.placeholder_symbols
        bvars = ca.vertcat(*[ca.vec(s) for s in syms]) if syms else ca.SX(0, 1)
        first = np.concatenate([[0], np.cumsum([s.numel() for s in syms])]).astype(int)
        res = tr.boundary_function(*syms)
        res = res if isinstance(res, (list, tuple)) else [res]
        sig = ca.SX.sym("lam_f")
        self.n_b = n_b = sum(ca.vec(v).numel() for v in res[1:])
        lam_b = ca.SX.sym("lam_b", n_b)
        gb = ca.vertcat(*[ca.vec(v / sc) for (_, _, _, sc), v in zip(ocp.boundary_constraints, res[1:])]) \
            if res[1:] else ca.SX(0, 1)
        Lb = sig * res[0] / ocp.objective[1] + (ca.dot(lam_b, gb) if n_b else 0)
        Hb, gradb = ca.hessian(Lb, bvars)
        self.integral_rows = integral_rows = [int(first[i]) for t in tr.node_terms for i in t["integral_placeholders"]]
        # the placeholders' values, integrals set to zero (their part comes from the nodes)
        vals = []
        for i, v in enumerate(tr.placeholder_values):
            v = ca.vec(v)
            vals.append(tr.X.zeros(v.numel()) if first[i] in integral_rows else v)
        bmap = _linear_map(ca.vertcat(*vals) if vals else tr.X(0, 1), w, p)
        if bmap is None:
            return
        # second derivatives in an integral and anything that varies with the NLP variables (an
        # integral or a placeholder with a nonzero row) would couple all nodes: not assembled
        varying = set(integral_rows) | set(np.flatnonzero(np.diff(bmap[0].indptr)).tolist())
        r, c = Hb.sparsity().get_triplet()
        if any((a in integral_rows and b in varying) or (b in integral_rows and a in varying) for a, b in zip(r, c)):
            return
        self.bmap = bmap
        self.boundary_lagrangian = ca.Function("boundary_lagrangian", [bvars, sig, lam_b], [Hb, gradb])
        self.boundary_jacobian = ca.Function("boundary_jacobian", [bvars], [ca.jacobian(gb, bvars)])
        # d f / d b: where the assembly applies, its integral entries do not vary with the NLP
        # variables, so it is exact at the placeholders' values with the integrals set to zero
        self.boundary_gradient = ca.Function("boundary_gradient", [bvars], [ca.gradient(res[0] / ocp.objective[1], bvars)])
        self.first = first
        self.n_bvars = bvars.numel()
        self.phases = []
        for terms in tr.node_terms:
            ph = self._phase(terms)
            if ph is None:
                return
            self.phases.append(ph)
        self.applies = True

    def _phase(self, terms):
        tr = self.tr
        w, p = tr.w, tr.constants_mx
        if not terms["collocation"]:
            return None
        F, n_c, N = terms["F"], terms["n_c"], terms["N"]
        nx, nu, nz = F.size1_in(1), F.size1_in(2), F.size1_in(3)
        n_pp, n_cc, n_ss = F.size1_in(4), F.size1_in(5), F.size1_in(6)
        n_path, n_q = F.size1_out(1), F.size1_out(2)
        # node variables y = (t, T, x, u, z, P), linear in the NLP variables: the node's time
        # t = t_start + T cg, not t_start and T apart (derivatives in t, where the sprint model's
        # geometry turns with the crank, are then taken once: 31 -> 27 ms per on/off Hessian)
        X = tr.X
        T = terms["T"]
        tn = ca.repmat(terms["t_start"], 1, n_c) + T * ca.DM(terms["cg"]).T  # repmat: see Transcription
        Y = ca.vertcat(tn, ca.repmat(T, 1, n_c), terms["x"], terms["u"], terms["z"], ca.repmat(terms["P"], 1, n_c))
        ny = Y.shape[0]
        ymap = _linear_map(ca.vec(Y), w, p)
        cmap = _linear_map(ca.vec(ca.vertcat(ca.repmat(terms["c"], 1, n_c), terms["s"])), w, p)
        if ymap is None or cmap is None or ymap[1].nnz or cmap[0].nnz:
            return None
        d = len(terms["dynamics_rows"])
        if nx and d * N != n_c:
            return None
        # differentiate only in what varies (a fixed phase time is a constant: in a fixed-time
        # sprint cycle its terms were 40 % of the node Hessian's instructions)
        active = np.flatnonzero(np.diff(ymap[0].indptr).reshape(n_c, ny).any(axis=0))
        hessian, jacobian, integrand_gradient, (hr, hc), (jr, jc), (qr, qc) = _node_derivatives(F, active,
                                                                                                self.compiled)
        # multipliers: node k d + j - 1 <- collocation rows row_j + i + nx k
        dyn_rows = np.zeros((nx, n_c), int)
        for j, row in enumerate(terms["dynamics_rows"]):
            for k in range(N):
                dyn_rows[:, k * d + j] = row + np.arange(nx) + nx * k
        path_rows, path_sc = [], []
        for first_row, n, sc in terms["path_rows"]:
            path_rows.append(first_row + np.arange(n)[:, None] + n * np.arange(n_c)[None, :])
            path_sc.append(np.broadcast_to(sc, (n,)))
        path_rows = np.vstack(path_rows) if path_rows else np.zeros((0, n_c), int)
        path_sc = np.concatenate(path_sc) if path_sc else np.zeros(0)
        xscale = np.asarray(terms["xscale"], float)
        return dict(
            n_c=n_c, N=N, ny=ny, nx=nx, nu=nu, nz=nz, n_cc=n_cc, n_path=n_path, n_q=n_q, ymap=ymap, cmap=cmap,
            hessian=hessian, jacobian=jacobian, integrand_gradient=integrand_gradient, q_rows=qr, q_cols=qc,
            h_rows=hr, h_cols=hc, j_rows=jr, j_cols=jc,
            dyn_rows=dyn_rows, dyn_coef=-1.0 / (N * xscale) if nx else np.zeros(0),
            path_rows=path_rows, path_coef=1.0 / path_sc if n_path else np.zeros(0),
            quad_weights=terms["quad_weights"], integrals=[int(self.first[i]) for i in terms["integral_placeholders"]])

    def _node_inputs(self, ph, xs, ps):
        Ay, _, cy = ph["ymap"]
        Yv = ca.reshape(_to_dm(Ay) @ xs + ca.DM(cy), ph["ny"], ph["n_c"])
        _, Bc, cc = ph["cmap"]
        Cv = ca.reshape(_to_dm(Bc) @ ps + ca.DM(cc), -1, ph["n_c"]) if Bc.shape[0] else ca.MX(0, ph["n_c"])
        nx, nu, nz, n_cc = ph["nx"], ph["nu"], ph["nz"], ph["n_cc"]
        return [Yv[0, :], Yv[1, :], Yv[2:2 + nx, :], Yv[2 + nx:2 + nx + nu, :], Yv[2 + nx + nu:2 + nx + nu + nz, :],
                Yv[2 + nx + nu + nz:, :], Cv[:n_cc, :], Cv[n_cc:, :]]

    def _boundary_values(self, xs, ps):
        Jb, Pb, cb = self.bmap
        return _to_dm(Jb) @ xs + _to_dm(Pb) @ ps + ca.DM(cb)

    def hessian(self):
        """``nlp_hess_l``: (x, p, lam_f, lam_g) -> upper triangle of the Hessian of lam_f f + lam_g' g."""
        nw = self.nw
        xs, ps = ca.MX.sym("x", nw), ca.MX.sym("p", self.n_p)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.ng)
        br = self.tr.boundary_rows
        lam_b = lam_g[br:br + self.n_b] if self.n_b else ca.MX(0, 1)
        Hb, gradb = self.boundary_lagrangian(self._boundary_values(xs, ps), lam_f, lam_b)
        Jdm = _to_dm(self.bmap[0])
        H = ca.mtimes(Jdm.T, ca.mtimes(Hb, Jdm))
        keys, cols, coefs, parts, offset = [], [], [], [], 0
        for ph in self.phases:
            n_c, nnz = ph["n_c"], len(ph["h_rows"])
            if not nnz:
                continue
            a_dyn = (ca.reshape(lam_g[ph["dyn_rows"].ravel(order="F").tolist()], ph["nx"], n_c) *
                     ca.DM(np.repeat(ph["dyn_coef"][:, None], n_c, 1))) if ph["nx"] else ca.MX(0, n_c)
            a_path = (ca.reshape(lam_g[ph["path_rows"].ravel(order="F").tolist()], ph["n_path"], n_c) *
                      ca.DM(np.repeat(ph["path_coef"][:, None], n_c, 1))) if ph["n_path"] else ca.MX(0, n_c)
            if ph["n_q"]:
                mu = ca.vertcat(*[gradb[i] for i in ph["integrals"]])
                a_quad = ca.mtimes(mu, ca.DM(ph["quad_weights"]).T)
            else:
                a_quad = ca.MX(0, n_c)
            out = ph["hessian"].map(n_c)(*self._node_inputs(ph, xs, ps), a_dyn, a_path, a_quad)
            parts.append(ca.vec(out))
            nodes = np.repeat(np.arange(n_c), nnz) * ph["ny"]
            k, i, j, coef = _pairs(ph["ymap"][0], nodes + np.tile(ph["h_rows"], n_c), nodes + np.tile(ph["h_cols"], n_c))
            keep = i <= j
            keys.append(i[keep] + nw * j[keep])
            cols.append(offset + k[keep])
            coefs.append(coef[keep])
            offset += n_c * nnz
        if parts:
            sp, M = _scatter(np.concatenate(keys), np.concatenate(cols), np.concatenate(coefs), nw, nw, offset)
            H = H + ca.MX(sp, ca.mtimes(M, ca.vertcat(*parts)))
        return ca.Function("nlp_hess_l", [xs, ps, lam_f, lam_g], [ca.triu(H)], ["x", "p", "lam_f", "lam_g"],
                           ["triu_hess_gamma_x_x"])

    def gradient(self):
        """``nlp_grad_f``: (x, p) -> (f, gradient of f): d f / d b times d b / d w, the rows of the
        integrals summed from each node's integrand gradient (CasADi's reverse sweep through the
        mapped node functions cost 4x an assembled Jacobian)."""
        tr, nw = self.tr, self.nw
        xs, ps = ca.MX.sym("x", nw), ca.MX.sym("p", self.n_p)
        ve = self.values
        f = ca.Function("f", [ve.w, ve.constants_mx], [ve.f])(xs, ps)
        gb = self.boundary_gradient(self._boundary_values(xs, ps))
        grad = ca.mtimes(_to_dm(self.bmap[0]).T, gb)
        n_int = len(self.integral_rows)
        int_index = {r: i for i, r in enumerate(self.integral_rows)}
        keys, cols, coefs, parts, offset = [], [], [], [], 0
        for ph in self.phases:
            n_c, nnz = ph["n_c"], len(ph["q_rows"])
            if not (ph["n_q"] and nnz):
                continue
            parts.append(ca.vec(ph["integrand_gradient"].map(n_c)(*self._node_inputs(ph, xs, ps))))
            node = np.repeat(np.arange(n_c), nnz)
            r_loc = np.tile(ph["q_rows"], n_c)
            k, i, a = _expand(ph["ymap"][0], node * ph["ny"] + np.tile(ph["q_cols"], n_c))
            keys_q, cols_q, coefs_q = _integral_entries(ph, r_loc[k], i, k, a, node[k], int_index)
            keys.append(keys_q)
            cols.append(offset + cols_q)
            coefs.append(coefs_q)
            offset += n_c * nnz
        if parts:
            sp, M = _scatter(np.concatenate(keys), np.concatenate(cols), np.concatenate(coefs), n_int, nw, offset)
            Q = ca.MX(sp, ca.mtimes(M, ca.vertcat(*parts)))
            grad = grad + ca.mtimes(Q.T, ca.vertcat(*[gb[r] for r in self.integral_rows]))
        return ca.Function("nlp_grad_f", [xs, ps], [f, ca.densify(grad)], ["x", "p"], ["f", "grad_f_x"])

    def jacobian(self):
        """``nlp_jac_g``: (x, p) -> (g, Jacobian of g)."""
        tr, nw, ng = self.tr, self.nw, self.ng
        xs, ps = ca.MX.sym("x", nw), ca.MX.sym("p", self.n_p)
        # constant rows: the linear constraint blocks and the collocation rows' linear part
        lin_rows, lin_cols, lin_vals = [np.zeros(0, int)], [np.zeros(0, int)], [np.zeros(0)]
        if tr.linear_rows:
            exprs = [ca.vec(expr) for _, expr in tr.linear_rows]
            m = _linear_map(exprs, tr.w, tr.constants_mx)
            if m is None:
                for row, expr in tr.linear_rows:  # which block is not linear
                    if _linear_map(expr, tr.w, tr.constants_mx) is None:
                        raise ValueError(f"constraint rows from {row}: marked linear but are not.")
            first = np.concatenate([[0], np.cumsum([e.numel() for e in exprs])]).astype(int)
            m = m[0].tocoo()
            block = np.searchsorted(first, m.row, side="right") - 1
            rows_at = np.array([row for row, _ in tr.linear_rows], int)
            lin_rows.append(m.row - first[block] + rows_at[block])
            lin_cols.append(m.col)
            lin_vals.append(m.data)
        lin = sps.csr_matrix((np.concatenate(lin_vals), (np.concatenate(lin_rows), np.concatenate(lin_cols))),
                             shape=(ng, nw))
        J = ca.MX(_to_dm(lin))
        # node rows, and each integral's gradient (rows of Q) for the boundary rows
        n_int = len(self.integral_rows)
        int_index = {r: i for i, r in enumerate(self.integral_rows)}
        keys, cols, coefs, qkeys, qcols, qcoefs, parts, offset = [], [], [], [], [], [], [], 0
        for ph in self.phases:
            n_c, nx, n_path = ph["n_c"], ph["nx"], ph["n_path"]
            nnz = len(ph["j_rows"])
            if not nnz:
                continue
            parts.append(ca.vec(ph["jacobian"].map(n_c)(*self._node_inputs(ph, xs, ps))))
            node = np.repeat(np.arange(n_c), nnz)
            r_loc = np.tile(ph["j_rows"], n_c)
            k, i, a = _expand(ph["ymap"][0], node * ph["ny"] + np.tile(ph["j_cols"], n_c))
            n_k, r_k = node[k], r_loc[k]
            dyn = r_k < nx
            pth = (r_k >= nx) & (r_k < nx + n_path)
            quad = r_k >= nx + n_path
            grow = np.zeros(len(k), int)
            coef = a.copy()
            grow[dyn] = ph["dyn_rows"][r_k[dyn], n_k[dyn]]
            coef[dyn] *= ph["dyn_coef"][r_k[dyn]]
            grow[pth] = ph["path_rows"][r_k[pth] - nx, n_k[pth]]
            coef[pth] *= ph["path_coef"][r_k[pth] - nx]
            sel = dyn | pth
            keys.append(grow[sel] + ng * i[sel])
            cols.append(offset + k[sel])
            coefs.append(coef[sel])
            if quad.any():
                keys_q, cols_q, coefs_q = _integral_entries(ph, r_k[quad] - nx - n_path, i[quad], k[quad], coef[quad],
                                                            n_k[quad], int_index)
                qkeys.append(keys_q)
                qcols.append(offset + cols_q)
                qcoefs.append(coefs_q)
            offset += n_c * nnz
        h = ca.vertcat(*parts) if parts else ca.MX(0, 1)
        if keys:
            sp, M = _scatter(np.concatenate(keys), np.concatenate(cols), np.concatenate(coefs), ng, nw, offset)
            J = J + ca.MX(sp, ca.mtimes(M, h))
        if self.n_b:
            # boundary rows: d g_b / d b times d b / d w (constant, plus the integrals' gradients)
            Jb = ca.MX(_to_dm(self.bmap[0]))
            if qkeys:
                sp, M = _scatter(np.concatenate(qkeys), np.concatenate(qcols), np.concatenate(qcoefs), n_int, nw, offset)
                place = sps.csr_matrix((np.ones(n_int), (self.integral_rows, np.arange(n_int))),
                                       shape=(self.n_bvars, n_int))
                Jb = Jb + ca.mtimes(_to_dm(place), ca.MX(sp, ca.mtimes(M, h)))
            Gb = self.boundary_jacobian(self._boundary_values(xs, ps))
            put = sps.csr_matrix((np.ones(self.n_b), (tr.boundary_rows + np.arange(self.n_b), np.arange(self.n_b))),
                                 shape=(ng, self.n_b))
            J = J + ca.mtimes(_to_dm(put), ca.mtimes(Gb, Jb))
        ve = self.values
        g = ca.Function("g", [ve.w, ve.constants_mx], [ve.g])(xs, ps)
        return ca.Function("nlp_jac_g", [xs, ps], [g, J], ["x", "p"], ["g", "jac_g_x"])


def _integral_entries(ph, q, i, k, a, nodes, int_index):
    """(keys, columns, coefficients) for ``_scatter`` of the integrals' rows (n_int x nw): integrand
    ``q`` of node ``nodes`` at NLP variable ``i``, from node value ``k`` with linear-map coefficient
    ``a``, weighed by the node's quadrature weight (the Jacobian's and the gradient's alike)."""
    q_i = np.array([int_index[ph["integrals"][j]] for j in q], int)
    return q_i + len(int_index) * i, k, a * np.asarray(ph["quad_weights"])[nodes]


_derivatives: dict = {}  # (node function's code, active inputs, compiled) -> _node_derivatives' result
_derivatives_of: dict = {}  # (id(F), active inputs, compiled) -> (F, the same result): no code generation


def _node_derivatives(F, active, compile_them):
    """(node Hessian, node Jacobian, node integrand gradient, and their (rows, cols) in y) of node
    function ``F`` in its inputs y = (t, T, x, u, z, P) at positions ``active``.  Built once per process for
    each distinct F (the phases of one model share it; on/off sprint: 16 symbolic Hessians were
    0.5 s of each build, their code generation for the compiler 2 s)."""
    same = (id(F), tuple(int(a) for a in active), bool(compile_them))
    known = _derivatives_of.get(same)
    if known is not None and known[0] is F:  # the same Function object: phases and builds share theirs
        return known[1]
    code = compiled_source(F).replace(F.name(), "rhs")
    key = (hashlib.sha256(code.encode()).hexdigest(), tuple(int(a) for a in active), bool(compile_them))
    if key in _derivatives:
        return remember(_derivatives_of, same, (F, _derivatives[key]))[1]
    nx, nu, nz = F.size1_in(1), F.size1_in(2), F.size1_in(3)
    n_pp, n_cc, n_ss = F.size1_in(4), F.size1_in(5), F.size1_in(6)
    n_path, n_q = F.size1_out(1), F.size1_out(2)
    t_s, T_s = ca.SX.sym("t"), ca.SX.sym("T")
    x_s, u_s, z_s = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("z", nz)
    P_s, c_s, s_s = ca.SX.sym("P", n_pp), ca.SX.sym("c", n_cc), ca.SX.sym("s", n_ss)
    a_dyn, a_path, a_quad = ca.SX.sym("a_dyn", nx), ca.SX.sym("a_path", n_path), ca.SX.sym("a_quad", n_q)
    xdot, path, quad = F(t_s, x_s, u_s, z_s, P_s, c_s, s_s)
    y = ca.vertcat(t_s, T_s, x_s, u_s, z_s, P_s)
    ya = y[[int(a) for a in active]]
    outs = ca.vertcat(T_s * xdot, path, T_s * quad)
    ell = ca.dot(ca.vertcat(a_dyn, a_path, a_quad), outs)
    Hn = ca.hessian(ell, ya)[0]
    Jn = ca.jacobian(outs, ya)
    Jq = ca.jacobian(T_s * quad, ya)
    inputs = [t_s, T_s, x_s, u_s, z_s, P_s, c_s, s_s]
    hr, hc = (active[np.asarray(v, int)] for v in Hn.sparsity().get_triplet())
    jr, jc = Jn.sparsity().get_triplet()
    qr, qc = Jq.sparsity().get_triplet()
    hessian = ca.Function("node_hessian", inputs + [a_dyn, a_path, a_quad], [Hn.nz[:]])
    jacobian = ca.Function("node_jacobian", inputs, [Jn.nz[:]])
    integrand_gradient = ca.Function("node_integrand_gradient", inputs, [Jq.nz[:]])
    if compile_them:
        hessian, jacobian, integrand_gradient = (compiled(f) for f in (hessian, jacobian, integrand_gradient))
    out = _derivatives[key] = (hessian, jacobian, integrand_gradient, (hr, hc),
                               (np.asarray(jr, int), active[np.asarray(jc, int)]),
                               (np.asarray(qr, int), active[np.asarray(qc, int)]))
    return remember(_derivatives_of, same, (F, out))[1]
