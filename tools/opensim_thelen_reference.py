"""Regenerate tests/fixtures/thelen2003_opensim_reference.csv with OpenSim itself.

Runs only in its own virtual environment (PyPI `opensim` cannot share a process
with PyPI `casadi`):  make opensim-reference   (see the Makefile).

For several gait2392 muscles and joint configurations it sets activation,
excitation and fibre length, chosen so that the force-velocity multiplier lands
in each region of OpenSim's Thelen2003Muscle (concentric and eccentric linear
extrapolation, concentric, eccentric, near isometric), with tendons in toe and
linear regions and fibres short and long of optimal length, and records what
OpenSim computes.  This script never imports the project.
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np
import opensim as osim

MUSCLES = ["soleus_r", "vas_lat_r", "rect_fem_r", "bifemlh_r", "med_gas_r", "glut_max2_r",
           "tib_ant_r", "per_long_r"]
# hip flexion, knee angle, ankle angle [deg], OpenSim conventions
CONFIGS = [(0.0, -5.0, 0.0), (45.0, -60.0, 15.0), (80.0, -110.0, -25.0), (20.0, -30.0, -10.0)]
# target force-velocity multipliers: below 0 (concentric extrapolation), concentric, isometric,
# eccentric, above 0.95*Flen (eccentric extrapolation)
FV_TARGETS = [-0.05, 0.2, 0.7, 1.0, 1.3, 1.65, 1.78]
ACTIVATIONS = [1.0, 0.4, 0.05]
EXCITATIONS = [0.0, 0.6, 1.0]
COLUMNS = ["muscle", "hip_flexion_deg", "knee_angle_deg", "ankle_angle_deg", "mt_length_m",
           "activation", "excitation", "fiber_length_m",
           "fiber_velocity_m_s", "norm_fiber_velocity", "tendon_force_N", "active_fiber_force_N",
           "passive_fiber_force_N", "pennation_angle_rad", "tendon_length_m",
           "active_force_length_multiplier", "passive_force_multiplier", "force_velocity_multiplier",
           "activation_derivative_1_s"]


def _thelen_curves(mus):
    """Just enough of the model to aim fibre lengths at a target force (not the reference)."""
    lopt, lts = mus.getOptimalFiberLength(), mus.getTendonSlackLength()
    h = lopt * math.sin(mus.getPennationAngleAtOptimalFiberLength())
    e0 = mus.get_FmaxTendonStrain()
    etoe = 99 * e0 * math.e ** 3 / (166 * math.e ** 3 - 67)
    klin = 0.67 / (e0 - etoe)

    def fse(strain):
        if strain <= 0:
            return 0.0
        if strain <= etoe:
            return 0.33 * (math.exp(3 * strain / etoe) - 1) / (math.e ** 3 - 1)
        return klin * (strain - etoe) + 0.33

    def fl(lm):
        return math.exp(-((lm / lopt - 1) ** 2) / mus.get_KshapeActive())

    def fpe(lm):
        x = lm / lopt
        kpe, e0m = mus.get_KshapePassive(), mus.get_FmaxMuscleStrain()
        return (math.exp(kpe * (x - 1) / e0m) - 1) / (math.exp(kpe) - 1) if x > 1 else 0.0

    def fv_of(lm, lmt, a):
        cos_phi = math.sqrt(1 - (h / lm) ** 2)
        ft = fse((lmt - lm * cos_phi) / lts - 1)
        return (ft / cos_phi - fpe(lm)) / (a * fl(lm))

    return fv_of, h


def fiber_length_for(mus, lmt, a, fv_target):
    """Fibre length (bisection) at which OpenSim's equilibrium gives roughly the target fv."""
    fv_of, h = _thelen_curves(mus)
    lopt = mus.getOptimalFiberLength()
    lo, hi = max(0.45 * lopt, 1.05 * h), 1.6 * lopt
    grid = np.linspace(lo, hi, 400)
    vals = np.array([fv_of(lm, lmt, a) for lm in grid])
    # fv decreases with fibre length (tendon unloads); take the crossing nearest optimal length
    cross = np.nonzero(np.diff(np.sign(vals - fv_target)))[0]
    if len(cross) == 0:
        return None
    i = cross[np.argmin(np.abs(grid[cross] - lopt))]
    a_, b_ = grid[i], grid[i + 1]
    for _ in range(60):
        mid = 0.5 * (a_ + b_)
        if np.sign(fv_of(mid, lmt, a) - fv_target) == np.sign(fv_of(a_, lmt, a) - fv_target):
            a_ = mid
        else:
            b_ = mid
    return 0.5 * (a_ + b_)


def main(argv=None):
    here = Path(__file__).resolve().parent.parent
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default=here / "muscles/data/gait2392_thelen2003muscle.osim")
    p.add_argument("--out", default=here / "tests/fixtures/thelen2003_opensim_reference.csv")
    args = p.parse_args(argv)

    osim.Logger.setLevelString("error")
    model = osim.Model(str(args.model))
    state = model.initSystem()
    actuators = model.getActuators()
    index = {actuators.get(i).getName(): i for i in range(actuators.getSize())}
    coords = model.getCoordinateSet()
    # pelvic tilt as in Martin & Nichols; other coordinates neutral
    coords.get("pelvis_tilt").setValue(state, math.radians(-3.0))
    rows = []
    for name in MUSCLES:
        mus = osim.Thelen2003Muscle.safeDownCast(model.getMuscles().get(name))
        for hip, knee, ankle in CONFIGS:
            coords.get("hip_flexion_r").setValue(state, math.radians(hip))
            coords.get("knee_angle_r").setValue(state, math.radians(knee))
            coords.get("ankle_angle_r").setValue(state, math.radians(ankle))
            model.realizeVelocity(state)
            lmt = mus.getLength(state)
            for a in ACTIVATIONS:
                for fv in FV_TARGETS:
                    lm = fiber_length_for(mus, lmt, a, fv)
                    if lm is None:
                        continue
                    for u in EXCITATIONS:
                        mus.setActivation(state, a)
                        mus.setFiberLength(state, lm)
                        model.realizeVelocity(state)
                        controls = osim.Vector(actuators.getSize(), 0.0)
                        controls.set(index[name], u)
                        model.setControls(state, controls)
                        model.realizeAcceleration(state)
                        model.computeStateVariableDerivatives(state)
                        rows.append([
                            name, hip, knee, ankle, lmt, a, u, lm,
                            mus.getFiberVelocity(state), mus.getNormalizedFiberVelocity(state),
                            mus.getTendonForce(state), mus.getActiveFiberForce(state),
                            mus.getPassiveFiberForce(state), mus.getPennationAngle(state),
                            mus.getTendonLength(state), mus.getActiveForceLengthMultiplier(state),
                            mus.getPassiveForceMultiplier(state), mus.getForceVelocityMultiplier(state),
                            mus.getStateVariableDerivativeValue(state, "activation"),
                        ])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as f:
        f.write(f"# Generated by tools/opensim_thelen_reference.py with OpenSim {osim.__version__}; do not edit.\n")
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([r[0]] + [repr(float(x)) for x in r[1:]])
    print(f"wrote {len(rows)} rows for {len(MUSCLES)} muscles to {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
