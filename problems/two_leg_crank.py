"""Two legs on a crank with a flywheel load (Raasch et al. 1997): the start-up model.

Generalised coordinates s = (crank angle, right foot angle, left foot angle) [rad]; each leg is
the closed chain of :class:`problems.pedalling_dynamics.PlanarLeg` (hip fixed, foot fixed to its
pedal), the left pedal half a turn from the right.  The equations of motion come from each leg's
CasADi Lagrangian mapped through its exact pedal kinematics, q_leg = q_leg(s):
    (sum J^T M J + I_crank e e^T) s'' = sum J^T (Q_leg - h(q, q', J' s')) - e tau_friction,
plus muscles: 9 sets per leg (gait10dof18musc paths, Raasch's sets), the generic Hill model of
:mod:`muscles.generic_hill` (compliant tendon, fibre damping) and first-order activation.

Crank angle as :mod:`problems.pedalling_dynamics`: 0 = right pedal at top dead centre, increasing
in the pedalling direction; the right crank 90 deg before TDC is -pi/2.

Status (issue 4, section 3): equations of motion, ergometer load, rest posture, forward
simulation and the four-group excitation exist and are tested (power identity, energy balance of
a simulation); the start-up optimal control problem does not exist yet.  From the rest posture
every four-group pattern on a 30 deg grid of the two onsets drives a knee to full extension within
0.06-0.52 s: the feet rotate on the pedals long before the 13.8 kg m^2 flywheel has turned.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from muscles.activation import FirstOrderActivation
from muscles.generic_hill import GenericHillMuscles
from muscles.geometry import gait10dof18musc_path
from muscles.opensim_model import DATA_DIR, GAIT10DOF18MUSC, read_hill_parameters
from .pedalling_dynamics import LegSegments, PlanarLeg, SprintBike
from .van_soest_casius import seat_height_factor

# Raasch's nine excitation sets and the gait10dof18musc muscle that stands for each
MUSCLE_SETS = ("GMAX", "HAM", "RF", "VAS", "GAS", "SOL", "TA", "BFsh", "IL")
OPENSIM_MUSCLE = {"GMAX": "glut_max_r", "HAM": "hamstrings_r", "RF": "rect_fem_r", "VAS": "vasti_r",
                  "GAS": "gastroc_r", "SOL": "soleus_r", "TA": "tib_ant_r", "BFsh": "bifemsh_r", "IL": "iliopsoas_r"}
LEGS = ("right", "left")


@dataclass(frozen=True)
class ErgometerLoad:
    """A Monark-type friction ergometer seen from the crank (Fregly 1993's effective-load idea,
    used by Raasch et al.): the flywheel as an effective crank inertia, the friction band as a
    resistive crank torque.

    Values (Monark 814E/824E type; state them when you report results):
    - 6.0 m of flywheel rim per crank revolution (Monark's calibration constant), so a band force
      F brakes the crank with F * 6.0 / (2 pi) = 0.955 m * F (19.1 N m at Raasch's 20 N);
    - flywheel moment of inertia 1.0 kg m^2 (our estimate, not a published value: a ~20 kg
      rim-loaded flywheel of radius 0.257 m, the radius that gives 6 m per crank revolution with
      52/14 gearing) -> 1.0 * (52/14)^2 = 13.8 kg m^2 at the crank.
    The friction torque is smoothed near zero speed (tanh, ``friction_smoothing_rad_s``): the crank
    only turns forwards here, and the start is from rest."""

    friction_force_N: float = 20.0
    rim_travel_per_crank_rev_m: float = 6.0
    flywheel_inertia_kgm2: float = 1.0
    gear_ratio: float = 52.0 / 14.0
    friction_smoothing_rad_s: float = 0.2

    def __post_init__(self):
        for name in ("friction_force_N", "rim_travel_per_crank_rev_m", "flywheel_inertia_kgm2", "gear_ratio",
                     "friction_smoothing_rad_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"ErgometerLoad: {name} must be a finite number >= 0, got {v}.")

    @property
    def effective_inertia_kgm2(self):
        return self.flywheel_inertia_kgm2 * self.gear_ratio ** 2

    @property
    def friction_torque_Nm(self):
        return self.friction_force_N * self.rim_travel_per_crank_rev_m / (2 * math.pi)

    def friction_torque(self, crank_velocity):
        return self.friction_torque_Nm * ca.tanh(crank_velocity / self.friction_smoothing_rad_s)


def raasch_muscles(fmax_scale=1.25, activation=None) -> GenericHillMuscles:
    """The 9 sets of one leg as generic Hill muscles with gait10dof18musc's parameters (the same
    file as their paths, so tendon slack lengths fit the paths), F_max x ``fmax_scale`` (Raasch
    raised all peak forces by 25 % so that the model accelerated the crank like the subjects)."""
    if not (np.isfinite(fmax_scale) and fmax_scale > 0):
        raise ValueError(f"fmax_scale must be > 0, got {fmax_scale}.")
    p = [read_hill_parameters(OPENSIM_MUSCLE[s], GAIT10DOF18MUSC) for s in MUSCLE_SETS]
    return GenericHillMuscles(
        names=MUSCLE_SETS, max_isometric_force=fmax_scale * np.array([x["max_isometric_force"] for x in p]),
        optimal_fiber_length=np.array([x["optimal_fiber_length"] for x in p]),
        tendon_slack_length=np.array([x["tendon_slack_length"] for x in p]),
        pennation_angle_at_optimal=np.array([x["pennation_angle_at_optimal"] for x in p]),
        activation_dynamics=activation or FirstOrderActivation(0.011, 0.068))


def neutral_ankle_angle(path=DATA_DIR / "gait10dof18musc_leg_geometry.csv"):
    """PlanarLeg's ankle angle (shank minus the pedal->ankle line) [rad] at OpenSim ankle angle 0
    of gait10dof18musc: the mtp->ankle line is not at right angles to the shank there (-71.3 deg,
    not -90 deg), so a plain -pi/2 offset would put the muscles 18.7 deg off in dorsiflexion."""
    import pandas as pd

    t = pd.read_csv(path, comment="#")
    shank = np.arctan2(t.knee_y - t.ankle_y, t.knee_x - t.ankle_x)
    foot = np.arctan2(t.ankle_y - t.mtp_y, t.ankle_x - t.mtp_x)
    return float(np.mean(shank - foot))


NEUTRAL_ANKLE = neutral_ankle_angle()


def opensim_joint_angles(joints):
    """(hip flexion, knee angle, ankle angle) in gait10dof18musc's conventions from PlanarLeg's
    (ankle, knee, hip) [rad]; the pedal is taken at the metatarsal heads (OpenSim's mtp)."""
    return {"hip": -joints[2], "knee": -joints[1], "ankle": -(joints[0] - NEUTRAL_ANKLE)}


@dataclass(frozen=True)
class TwoLegCrank:
    """Two legs, crank and ergometer: dynamics as CasADi Functions (built once per instance)."""

    segments: LegSegments = field(default_factory=LegSegments.from_csv)
    bike: SprintBike | None = None
    muscles: GenericHillMuscles = field(default_factory=raasch_muscles)
    load: ErgometerLoad = field(default_factory=ErgometerLoad)
    passive_joint_moments: bool = True  # Raasch: damped non-linear torsional springs

    def __post_init__(self):
        if self.bike is None:
            object.__setattr__(self, "bike", SprintBike.from_seat_height(self.segments,
                                                                         seat_height_factor=seat_height_factor()))

    @cached_property
    def leg(self):
        return PlanarLeg(self.segments, self.bike, passive_joint_moments=self.passive_joint_moments)

    @property
    def n_muscles(self):  # both legs
        return 2 * self.muscles.n

    @property
    def crank_inertia_kgm2(self):
        """Effective ergometer inertia plus both crank arms about the axle."""
        c = self.segments.crank
        return self.load.effective_inertia_kgm2 + 2 * (c.inertia_kgm2 + c.mass_kg * (c.length_m - c.com_from_distal_m) ** 2)

    def leg_coordinates(self, s):
        """q of each leg (pedal x, pedal y, foot angle) from s = (crank, right foot, left foot)."""
        r = self.bike.crank_length_m
        th = s[0]
        return [ca.vertcat(r * ca.sin(th), r * ca.cos(th), s[1]), ca.vertcat(-r * ca.sin(th), -r * ca.cos(th), s[2])]

    @cached_property
    def leg_muscle_lengths(self):
        """l_MT [m] of one leg's 9 sets as a Function of that leg's q."""
        q = ca.SX.sym("q", 3)
        ang = opensim_joint_angles(self.leg.joint_angles(q))
        return ca.Function("leg_mtc_length", [q], [ca.vertcat(*[gait10dof18musc_path(OPENSIM_MUSCLE[m]).length(ang)
                                                                 for m in MUSCLE_SETS])])

    @cached_property
    def leg_muscle_jacobian(self):
        """d l_MT / dq (9 x 3) of one leg as a Function of that leg's q."""
        q = ca.SX.sym("q", 3)
        return ca.Function("leg_mtc_jacobian", [q], [ca.jacobian(self.leg_muscle_lengths(q), q)])

    @cached_property
    def functions(self):
        leg, mus, n = self.leg, self.muscles, self.muscles.n
        s, sd = ca.SX.sym("s", 3), ca.SX.sym("sd", 3)
        lce = ca.SX.sym("lce_rel", 2 * n)  # l_M / l_opt
        vce = ca.SX.sym("v_rel", 2 * n)  # v_M / (v_max l_opt), + lengthening
        act = ca.SX.sym("activation", 2 * n)
        fmax = np.tile(mus.max_isometric_force, 2)
        qs = self.leg_coordinates(s)
        Js = [ca.jacobian(q, s) for q in qs]
        qds = [ca.mtimes(J, sd) for J in Js]
        lmt = ca.vertcat(*[self.leg_muscle_lengths(q) for q in qs])
        lmt_dot = ca.jtimes(lmt, s, sd)
        legs = [slice(k * n, (k + 1) * n) for k in range(2)]
        resid = ca.vertcat(*[mus.equilibrium_residual(act[i], lce[i], vce[i], lmt[i]) for i in legs])
        force = ca.vertcat(*[mus.tendon_force_norm(lce[i], lmt[i]) for i in legs]) * fmax
        e = ca.DM([1.0, 0.0, 0.0])
        I_c = self.crank_inertia_kgm2
        M = I_c * ca.SX(ca.mtimes(e, e.T))
        rhs = -e * self.load.friction_torque(sd[0])
        Q_legs, passive_power, leg_E = [], 0, 0
        for k, (q, J, qd) in enumerate(zip(qs, Js, qds)):
            pm = leg.passive_moments(q, qd)
            Q_leg = -ca.mtimes(self.leg_muscle_jacobian(q).T, force[k * n:(k + 1) * n]) + leg.generalised_forces(pm, q)
            Q_legs.append(Q_leg)
            M = M + ca.mtimes([J.T, leg.mass_matrix(q), J])
            rhs = rhs + ca.mtimes(J.T, Q_leg - leg.inverse_dynamics(q, qd, ca.jtimes(qd, s, sd)))
            passive_power = passive_power + ca.dot(pm, leg.joint_velocities(q, qd))
            leg_E = leg_E + leg.energy(q, qd)[0]
        sdd = ca.solve(M, rhs)
        # each muscle's power split (Fregly & Zajac 1996): its force alone, at this state, accelerates
        # the system by M^-1 Q_i; the crank's share of the energy rate that causes is I_c w a_i[0],
        # the rest goes to the limb segments (the two add up to the muscle's power s'^T Q_i)
        Q_each = ca.horzcat(*[ca.mtimes(J.T, -ca.mtimes(self.leg_muscle_jacobian(q).T,
                                                         ca.diag(force[k * n:(k + 1) * n])))
                              for k, (q, J) in enumerate(zip(qs, Js))])
        power_to_crank = (I_c * sd[0]) * ca.solve(M, Q_each)[0, :].T
        power_of_each = ca.mtimes(Q_each.T, sd)
        # the same equations in implicit form (no solve): what a collocation problem constrains
        sdd_free = ca.SX.sym("sdd", 3)
        dynamics_residual = ca.mtimes(M, sdd_free) - rhs
        # force of each crank on its foot from the leg's pedal rows; its reaction drives the crank
        th = s[0]
        tangential, radial = [], []
        for k, (q, J, qd, Q_leg) in enumerate(zip(qs, Js, qds, Q_legs)):
            qdd = ca.mtimes(J, sdd) + ca.jtimes(qd, s, sd)
            f_on_crank = -(leg.inverse_dynamics(q, qd, qdd)[0:2] - Q_leg[0:2])
            sign = 1.0 if k == 0 else -1.0
            t_hat = sign * ca.vertcat(ca.cos(th), -ca.sin(th))
            r_hat = sign * ca.vertcat(ca.sin(th), ca.cos(th))
            tangential.append(ca.dot(f_on_crank, t_hat))
            radial.append(ca.dot(f_on_crank, r_hat))
        E_total = 0.5 * I_c * sd[0] ** 2 + leg_E
        energy_rate = ca.jtimes(E_total, ca.vertcat(s, sd), ca.vertcat(sd, sdd))
        names = ["s", "sd", "lce_rel", "v_rel", "activation"]
        args = [s, sd, lce, vce, act]
        reach = ca.vertcat(*[leg.hip_ankle_distance(q) for q in qs]) / (
            self.segments.upper_leg.length_m + self.segments.lower_leg.length_m)
        return {
            "accelerations": ca.Function("accelerations", args, [sdd], names, ["sdd"]),
            "equilibrium": ca.Function("equilibrium", args, [resid], names, ["residual"]),
            "dynamics_residual": ca.Function("dynamics_residual", args + [sdd_free], [dynamics_residual],
                                             names + ["sdd"], ["residual"]),
            "mtc_length": ca.Function("mtc_length", [s], [lmt]),
            "reach": ca.Function("reach", [s], [reach]),
            "outputs": ca.Function("outputs", args,
                                   [force, -force * lmt_dot, passive_power, self.load.friction_torque(sd[0]) * sd[0],
                                    0.5 * I_c * sd[0] ** 2, leg_E, ca.vertcat(*tangential), ca.vertcat(*radial),
                                    ca.vertcat(*[leg.joint_angles(q) for q in qs]), lmt_dot, lmt, energy_rate,
                                    power_of_each, power_to_crank, sdd],
                                   names, ["muscle_force", "mtc_power", "passive_power", "friction_power",
                                           "flywheel_energy", "leg_energy", "tangential_force", "radial_force",
                                           "joint_angles", "mtc_velocity", "mtc_length", "energy_rate",
                                           "muscle_power", "muscle_power_to_crank", "sdd"]),
        }


# ---------------------------------------------------------------------- forward simulation
class ForwardModel:
    """Explicit ODE of :class:`TwoLegCrank` for scipy: x = (s, s', l_M/l_opt, activation).  The
    fibre velocity is solved from the force equilibrium of each muscle by a bracketed Newton
    iteration (the residual increases monotonically with velocity, thanks to fibre damping; plain
    Newton from v = 0 overshoots where the force-velocity curve flattens)."""

    def __init__(self, model: TwoLegCrank):
        self.model = m = model
        n2 = m.n_muscles
        s, sd = ca.SX.sym("s", 3), ca.SX.sym("sd", 3)
        lce, v, a = ca.SX.sym("lce", n2), ca.SX.sym("v", n2), ca.SX.sym("a", n2)
        r = m.functions["equilibrium"](s, sd, lce, v, a)
        dr = ca.jtimes(r, v, ca.DM.ones(n2))  # diagonal: each residual depends on its own velocity
        self._residual = ca.Function("residual_and_slope", [s, sd, lce, v, a], [r, dr])
        self._accel = m.functions["accelerations"]
        self._vmax = np.tile(m.muscles.max_contraction_velocity, 2)
        self.n2 = n2

    def fibre_velocity(self, s, sd, lce, a, tol=1e-12, iterations=80):
        """Normalised fibre velocity v_M/(v_max l_opt) in equilibrium (vector over both legs)."""
        lo, hi = np.full(self.n2, -50.0), np.full(self.n2, 50.0)
        v = np.zeros(self.n2)
        for _ in range(iterations):
            r, dr = (np.array(o).ravel() for o in self._residual(s, sd, lce, v, a))
            if np.max(np.abs(r)) < tol:
                break
            lo = np.where(r < 0, v, lo)
            hi = np.where(r > 0, v, hi)
            step = v - r / np.where(dr > 0, dr, np.nan)
            ok = np.isfinite(step) & (step > lo) & (step < hi)
            v = np.where(ok, step, 0.5 * (lo + hi))
        return v

    def rhs(self, x, u):
        n2 = self.n2
        s, sd, lce, a = x[0:3], x[3:6], x[6:6 + n2], x[6 + n2:]
        v = self.fibre_velocity(s, sd, lce, a)
        sdd = np.array(self._accel(s, sd, lce, v, a)).ravel()
        adot = self.model.muscles.activation_dynamics.derivative(u, a)
        return np.concatenate([sd, sdd, v * self._vmax, adot])

    def rest_state(self, crank_angle=-math.pi / 2):
        """The start of Raasch's simulations: all muscles off (activation 0), at rest, the crank at
        ``crank_angle`` [rad] (default: right crank 90 deg before TDC); the feet and fibre lengths where
        gravity, passive joint moments and passive muscle forces balance (the crank is held there by
        the friction band's static friction, which the smoothed friction torque does not model)."""
        from scipy.optimize import least_squares

        m, n2 = self.model, self.n2
        zeros = np.zeros(n2)

        def residual(z):
            s = np.array([crank_angle, z[0], z[1]])
            sdd = np.array(self._accel(s, np.zeros(3), z[2:], zeros, zeros)).ravel()
            r = np.array(m.functions["equilibrium"](s, np.zeros(3), z[2:], zeros, zeros)).ravel()
            return np.concatenate([sdd[1:], r])

        z0 = np.concatenate([np.radians([150.0, 150.0]), np.ones(n2)])
        sol = least_squares(residual, z0, xtol=1e-14, ftol=1e-14, gtol=1e-14)
        if not np.max(np.abs(sol.fun)) < 1e-8:
            raise RuntimeError(f"no rest posture found at crank angle {math.degrees(crank_angle):.0f} deg "
                               f"(residual {np.max(np.abs(sol.fun)):.1e}).")
        return np.concatenate([[crank_angle, sol.x[0], sol.x[1]], np.zeros(3), sol.x[2:], zeros])

    def simulate(self, x0, excitation, t_end, rtol=1e-6, atol=1e-8, max_step=2e-3):
        """Integrate from x0 for ``t_end`` [s] under ``excitation(t, x)`` (18 values in [0, 1], right
        leg's sets then the left's) with scipy LSODA; stops with ForwardSimulationError when a knee
        reaches 99.5 % of full extension (the closed chain cannot go further)."""
        from scipy.integrate import solve_ivp

        from .sprint import ForwardSimulationError

        reach = self.model.functions["reach"]

        def extended(t, x):
            return 0.995 - float(np.max(np.array(reach(x[:3])).ravel()))
        extended.terminal, extended.direction = True, -1
        r = solve_ivp(lambda t, x: self.rhs(x, np.asarray(excitation(t, x), float)), (0.0, t_end), np.asarray(x0, float),
                      method="LSODA", rtol=rtol, atol=atol, max_step=max_step, events=extended, dense_output=True)
        if r.status == 1:
            err = ForwardSimulationError(float(r.t[-1]), "a knee reached full extension")
            err.result = r  # the simulation up to there
            raise err
        if not r.success:
            raise ForwardSimulationError(float(r.t[-1]), r.message)
        return r


# Raasch's four functional groups; each alternates with its partner (E/F, T/B) and with the other leg
FOUR_GROUPS = {"E": ("VAS", "GMAX"), "F": ("IL", "BFsh"), "T": ("RF", "TA"), "B": ("HAM", "SOL", "GAS")}


def four_group_excitation(onset_E_deg, onset_T_deg):
    """Excitation(t, x) of the phase-controlled strategy: in each leg, E is on for the half crank
    turn starting at ``onset_E_deg`` (that leg's crank angle, 0 = its TDC) and F for the other half;
    T from ``onset_T_deg`` for half a turn and B for the rest; the left leg runs half a turn behind."""
    aE, aT = math.radians(onset_E_deg), math.radians(onset_T_deg)
    idx = {g: [MUSCLE_SETS.index(m) for m in ms] for g, ms in FOUR_GROUPS.items()}

    def excitation(t, x):
        u = np.zeros(2 * len(MUSCLE_SETS))
        for k, offset in enumerate((0.0, math.pi)):
            th = x[0] + offset
            on_E = np.mod(th - aE, 2 * math.pi) < math.pi
            on_T = np.mod(th - aT, 2 * math.pi) < math.pi
            for g, on in (("E", on_E), ("F", not on_E), ("T", on_T), ("B", not on_T)):
                u[[9 * k + i for i in idx[g]]] = 1.0 if on else 0.0
        return u
    return excitation
