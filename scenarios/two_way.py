"""Two-way coupled cam drive (issue 5): the cam speed answers the follower's force, so the loop closes.

    python -m scenarios.two_way [--short] [--out results/two_way]

The paper's axial rod (``PAPER_SPEC``, N = 10, "exact" modal stepper) on the ``CamDrive`` FMU: a cycloidal
rise and return of 0.02 m over pi each, on a shaft of inertia J driven at omega_set = 100 pi rad/s by a motor
of speed gain c_m. Wiring: cam.s/v/a -> beam.x_base/v_base/a_base and beam.F_base -> cam.F_follower.

Choice of J and c_m (strong coupling). The rod (m = 0.613 kg), taken as rigid, adds m s'(theta)^2 to the
shaft inertia; the cycloidal rise has s'_max = 2 h / beta = 0.0127 m/rad (Norton's C_v = 2), so m s'_max^2 =
9.9e-5 kg.m2. ``J = 5e-5`` kg.m2 makes J / s'_max^2 = 0.31 kg, half the rod mass: the follower's reflected
inertia is twice the shaft's at mid-rise. For a rigid rod an explicit exchange of F then has the loop gain
m s'^2 / J = 2 > 1 (the added-mass instability), while over a short step the elastic rod takes less force
than m a, so small steps are stable and large ones are not. ``c_m = 0.025`` N.m.s/rad gives the motor a time
constant J / c_m = 2 ms, a fifth of the rise, so it restores the speed within the cycle without hiding the
dip (the shaft slows from 314 to about 229 rad/s at mid-rise).

Delivers (a) a monolithic reference (one ODE for (q, y, theta, omega), scipy DOP853 at rtol 1e-8);
(b) the co-simulation error against it for Jacobi and Gauss-Seidel (cam first) with its observed order;
(c) the largest stable communication step of each ordering by bisection over FMU runs; (d) the linear
prediction: the spectral radius of the one-step map of the linearised scheme, built by perturbing the
combined state through one step of fsm_core.Simulation + CamDrive; (e) CSV, summary.json and a chart.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from fsm_core import BaseState, BeamSystem, CamDrive, CamProfile, Simulation, discretise, equilibrium, outputs
from fsm_core.base import BasePiece

from .paper_core import PAPER_SPEC

OMEGA_SET = 100.0 * math.pi                 # [rad/s], the paper's cam speed
J, C_M = 5e-5, 0.025                        # [kg.m2], [N.m.s/rad]: see the module docstring
N_SEGMENTS = 10
DAMPING = 0.02
CAM = {"rise": 0.02, "rise_angle": math.pi, "dwell_high_angle": 0.0, "return_angle": math.pi,
       "dwell_low_angle": 0.0, "rise_law": "cycloidal", "return_law": "cycloidal", "phase": 0.0,
       "base_radius": 0.05}
T_END = 10e-3                               # [s] about the rise (the shaft slows, so theta(T_END) < pi)
ORDERINGS = ("jacobi", "gauss-seidel")      # Gauss-Seidel: the cam steps first (scenarios/master.py)
SIGNALS = ("omega", "F_base", "v_tip")      # compared against the reference
CAM_TO_BEAM = (("s", "x_base"), ("v", "v_base"), ("a", "a_base"))
CAM_OUT = ("s", "v", "a", "theta", "omega", "torque")
BEAM_OUT = ("F_base", "v_tip", "x_tip")
REF_RTOL = 1e-8                             # reference: 2e-9 of F_base's peak from rtol 1e-9 (0-3 ms)
UNSTABLE_ERROR = 1.0                        # an error above 100 % of the peak counts as unstable


def beam_model(n_segments: int = N_SEGMENTS, damping_ratio: float = DAMPING):
    """The paper's rod, axial DOF set, ``n_segments`` segments, modal damping ratio of its fundamental."""
    return discretise(replace(PAPER_SPEC, n_segments=n_segments, dofs="axial", damping_ratio=damping_ratio))


def make_drive(J: float = J, c_m: float = C_M, omega_set: float = OMEGA_SET) -> CamDrive:
    """The study's CamDrive at t = 0 (theta = 0, omega = omega_set)."""
    return CamDrive(CamProfile(omega=omega_set, **CAM), J, c_m, omega_set)


# ---------------------------------------------------------------- (a) monolithic reference

class Monolithic:
    """Beam and drive as one ODE, state (q, y, theta, omega), shape (2n + 2,).

    The base is a callable built from the drive state: x_b = s(theta), v_b = s' omega,
    a_b = s'' omega^2 + s' omega_dot, with J omega_dot = c_m (omega_set - omega) - F_base s' and F_base the
    core's base load (fsm_core.outputs, joint 1's spring and damper: it does not depend on a_b).
    """

    def __init__(self, model, drive: CamDrive):
        self.model, self.drive = model, drive
        self._base = BaseState()
        self.system = BeamSystem(model, lambda t: self._base)

    def evaluate(self, t: float, z: np.ndarray):
        """(Evaluation, F_base [N], omega_dot [rad/s2]) at the state z."""
        n, d = self.model.n_dof, self.drive
        q, y, theta, omega = z[:n], z[n:2 * n], float(z[-2]), float(z[-1])
        s, ds, d2s, _ = (float(v) for v in d.profile.follower(theta))
        self._base = BaseState(s, ds * omega, d2s * omega**2)       # a_b does not change F_base
        F = float(outputs(self.model, self.system.evaluate(t, q, y), q, y).base_load[0])
        omega_dot = (d.c_m * (d.omega_set - omega) - F * ds) / d.J
        self._base = BaseState(s, ds * omega, d2s * omega**2 + ds * omega_dot)
        return self.system.evaluate(t, q, y), F, omega_dot

    def rhs(self, t: float, z: np.ndarray) -> np.ndarray:
        n = self.model.n_dof
        ev, _, omega_dot = self.evaluate(t, z)
        return np.concatenate([self.system.qdot(z[:n], z[n:2 * n]), ev.ydot, [z[-1], omega_dot]])

    def initial(self) -> np.ndarray:
        """The rod at rest in static equilibrium (tip force) on the base at rest, the shaft at omega0."""
        n = self.model.n_dof
        return np.concatenate([equilibrium(self.model, BaseState()), np.zeros(n),
                               [self.drive.theta, self.drive.omega]])

    def solve(self, t_end: float, rtol: float = REF_RTOL):
        """scipy DOP853 with dense output; returns the OdeResult."""
        sol = solve_ivp(self.rhs, (0.0, t_end), self.initial(), method="DOP853", rtol=rtol, atol=rtol * 1e-6,
                        dense_output=True)
        if not sol.success:
            raise RuntimeError(f"monolithic reference failed: {sol.message}")
        return sol

    def sample(self, sol, times: np.ndarray) -> dict:
        """omega, F_base, v_tip, theta at ``times`` from the dense output."""
        out = {k: np.empty(len(times)) for k in ("theta", "omega", "F_base", "v_tip")}
        n = self.model.n_dof
        for i, t in enumerate(times):
            z = sol.sol(t)
            ev, F, _ = self.evaluate(t, z)
            out["theta"][i], out["omega"][i], out["F_base"][i] = z[-2], z[-1], F
            out["v_tip"][i] = outputs(self.model, ev, z[:n], z[n:2 * n]).v_tip[0]
        return out


# ---------------------------------------------------------------- units: the FMUs or the core objects

class CoreCam:
    """CamDrive behind the get/set/step interface of the master loop (names as in the CamDrive FMU)."""

    def __init__(self, drive: CamDrive):
        self.drive = drive

    def get(self, names):
        o = self.drive.outputs()._asdict()
        return [o[n] for n in names]

    def set(self, name, value):
        assert name == "F_follower", name
        self.drive.set_input(value)

    def step(self, t, dt):
        self.drive.step(dt)


class CoreBeam:
    """fsm_core.Simulation behind the get/set/step interface (names as in the FiniteSegmentBeam FMU)."""

    def __init__(self, sim: Simulation):
        self.sim, self.inputs = sim, {}

    def get(self, names):
        s = self.sim.scalars()
        return [s[n] for n in names]

    def set(self, name, value):
        self.inputs[name] = value

    def step(self, t, dt):
        self.sim.set_input(*(self.inputs[k] for k in ("x_base", "v_base", "a_base")))
        self.sim.step_to(t + dt)


class FmuUnit:
    """A scenarios.master.Slave behind the same interface; a non-OK doStep raises."""

    def __init__(self, slave):
        self.slave = slave

    def get(self, names):
        return self.slave.get(list(names))

    def set(self, name, value):
        self.slave.set(name, value)

    def step(self, t, dt):
        self.slave.fmu.doStep(t, dt)


def core_units(model, drive: CamDrive):
    """(cam, beam) core units at t = 0: the beam at rest on the cam's initial motion."""
    o = drive.outputs()
    sim = Simulation(model, BasePiece(0.0, BaseState(o.s, o.v, o.a), "taylor"), integrator="exact")
    return CoreCam(drive), CoreBeam(sim)


# ---------------------------------------------------------------- (b), (c) the master loops

def exchange_and_step(cam, beam, ordering: str, t: float, dt: float) -> None:
    """One communication step from t, both directions of the loop.

    Jacobi: the cam's s, v, a and the beam's F_base, all at t, are exchanged, then both step from t.
    Gauss-Seidel: the cam takes F_base(t) and steps first; the beam then takes the cam's s, v, a at t + dt
    (as if they were values at t: the first-order lead of master.py's Gauss-Seidel) and steps.
    """
    if ordering == "jacobi":
        motion = cam.get([o for o, _ in CAM_TO_BEAM])
        force = beam.get(["F_base"])[0]
        for (_, inp), value in zip(CAM_TO_BEAM, motion):
            beam.set(inp, value)
        cam.set("F_follower", force)
        cam.step(t, dt)
        beam.step(t, dt)
    elif ordering == "gauss-seidel":
        cam.set("F_follower", beam.get(["F_base"])[0])
        cam.step(t, dt)
        for (_, inp), value in zip(CAM_TO_BEAM, cam.get([o for o, _ in CAM_TO_BEAM])):
            beam.set(inp, value)
        beam.step(t, dt)
    else:
        raise ValueError(f"ordering = {ordering!r} is not allowed: it must be one of {ORDERINGS}")


def couple(cam, beam, ordering: str, dt: float, t_end: float = T_END) -> tuple[dict, str | None]:
    """Run the loop from 0 to the last whole step before ``t_end``; returns (rows by name, failure or None).

    A refused step (FMU discard, FsmError) or a shaft speed beyond 10 omega_set ends the run; the rows then
    hold the points reached."""
    steps = int(math.floor(t_end / dt + 1e-9))
    names = ["time"] + [f"cam.{n}" for n in CAM_OUT] + [f"beam.{n}" for n in BEAM_OUT]
    rows, failure = [], None
    for k in range(steps + 1):
        t = k * dt
        rows.append([t, *cam.get(CAM_OUT), *beam.get(BEAM_OUT)])
        if not all(math.isfinite(v) for v in rows[-1]) or abs(rows[-1][5]) > 10 * OMEGA_SET:
            failure = f"diverged at t = {t:.6g} s (omega = {rows[-1][5]:.6g} rad/s)"
            break
        if k == steps:
            break
        try:
            exchange_and_step(cam, beam, ordering, t, dt)
        except Exception as err:                     # fmpy raises on fmi2Discard; the core raises FsmError
            failure = f"step from t = {t:.6g} s refused: {err}"
            break
    table = np.array(rows)
    return {n: table[:, i] for i, n in enumerate(names)}, failure


def fmu_units(dist: Path, work_limit: int = 20000):
    """Started (cam, beam) FMU units: CamDrive first (F_follower = 0: s'(0) = 0, so no effect), then the
    beam at rest on the cam's initial motion."""
    from .master import Slave
    cam = Slave(dist / "CamDrive.fmu", "cam", {"J": J, "c_m": C_M, "omega_set": OMEGA_SET, **CAM})
    beam = Slave(dist / "FiniteSegmentBeam.fmu", "beam", {"n_segments": N_SEGMENTS, "dofs": "axial",
                                                           "integrator": "exact", "work_limit": work_limit,
                                                           "damping_ratio": DAMPING})
    cam.start(0.0)
    beam.start(0.0, dict(zip([i for _, i in CAM_TO_BEAM], cam.get([o for o, _ in CAM_TO_BEAM]))))
    return cam, beam


def run_fmu(dist: Path, ordering: str, dt: float, t_end: float = T_END) -> tuple[dict, str | None, float]:
    """One FMU co-simulation; (rows, failure, wall time [s])."""
    start = time.perf_counter()
    cam, beam = fmu_units(dist)
    try:
        rows, failure = couple(FmuUnit(cam), FmuUnit(beam), ordering, dt, t_end)
    finally:
        for s in (cam, beam):
            try:
                s.stop()
            except Exception:
                pass
    return rows, failure, time.perf_counter() - start


def run_core(ordering: str, dt: float, t_end: float = T_END, model=None, drive=None):
    """The same loop over fsm_core.Simulation + CamDrive; (rows, failure, wall time [s])."""
    start = time.perf_counter()
    rows, failure = couple(*core_units(model or beam_model(), drive or make_drive()), ordering, dt, t_end)
    return rows, failure, time.perf_counter() - start


def errors(rows: dict, ref: Monolithic, sol) -> dict:
    """max |run - reference| / peak |reference| for omega - omega_set, F_base and v_tip at the run's points."""
    t = rows["time"]
    r = ref.sample(sol, t)
    pairs = {"omega": (rows["cam.omega"] - OMEGA_SET, r["omega"] - OMEGA_SET),
             "F_base": (rows["beam.F_base"], r["F_base"]), "v_tip": (rows["beam.v_tip"], r["v_tip"])}
    return {k: float(np.max(np.abs(a - b)) / np.max(np.abs(b))) for k, (a, b) in pairs.items()}


def is_stable(rows: dict, failure, ref: Monolithic, sol, t_end: float = T_END) -> bool:
    """Stable: the run reached t_end without a refused step and every error is within UNSTABLE_ERROR."""
    if failure or rows["time"][-1] < t_end - 2 * (rows["time"][1] - rows["time"][0]):
        return False
    return max(errors(rows, ref, sol).values()) <= UNSTABLE_ERROR


def bisect_limit(stable, lo: float, hi: float, rel: float = 0.02, log=print) -> tuple[float, float]:
    """(largest stable, smallest unstable) step within ``rel`` by bisection in log dt; ``stable(lo)`` and
    not ``stable(hi)`` are checked first."""
    if not stable(lo) or stable(hi):
        raise RuntimeError(f"bisection bracket [{lo:g}, {hi:g}] s does not straddle the stability limit")
    while hi / lo > 1 + rel:
        mid = math.sqrt(lo * hi)
        ok = stable(mid)
        log(f"  dt = {mid:.4g} s: {'stable' if ok else 'unstable'}")
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo, hi


# ---------------------------------------------------------------- (d) linear prediction

def scheme_state(drive: CamDrive, sim: Simulation) -> np.ndarray:
    """State of the co-simulation at a communication point, shape (2n + 6,): the beam's q, y and its running
    base input extrapolated to now (x, v, a), the shaft's theta, omega and the force it held."""
    b = sim.system.base(sim.t)
    return np.concatenate([sim.q, sim.y, [b.x, b.v, b.a, drive.theta, drive.omega, drive.F]])


def units_at(model, z: np.ndarray, t: float):
    """(CoreCam, CoreBeam) in the scheme state ``z`` at time ``t`` (a fresh Simulation and CamDrive)."""
    n = model.n_dof
    drive = make_drive()
    drive.load_state({"t": t, "theta": float(z[-3]), "omega": float(z[-2]), "F": float(z[-1])})
    base = BasePiece(t, BaseState(*(float(v) for v in z[2 * n:2 * n + 3])), "taylor")
    sim = Simulation(model, base, t0=t, q0=z[:n], y0=z[n:2 * n], integrator="exact")
    return CoreCam(drive), CoreBeam(sim)


def one_step(model, z: np.ndarray, t: float, dt: float, ordering: str) -> np.ndarray:
    """The scheme's map z(t) -> z(t + dt): one :func:`exchange_and_step` of the core units."""
    cam, beam = units_at(model, z, t)
    exchange_and_step(cam, beam, ordering, t, dt)
    return scheme_state(cam.drive, beam.sim)


def reference_state(ref: Monolithic, sol, t: float) -> np.ndarray:
    """The scheme state on the monolithic solution at t (running input = the drive's motion, held F = F_base)."""
    n = ref.model.n_dof
    z = sol.sol(t)
    ev, F, _ = ref.evaluate(t, z)
    b = ev.base
    return np.concatenate([z[:2 * n], [b.x, b.v, b.a, z[-2], z[-1], F]])


def step_jacobian(model, z: np.ndarray, t: float, dt: float, ordering: str) -> np.ndarray:
    """d z(t + dt) / d z(t) by central differences, shape (2n + 6, 2n + 6). The beam is linear; the relative
    step 1e-6 leaves a truncation error of order 1e-12 for the cam's smooth nonlinearity."""
    n = model.n_dof
    typical = np.concatenate([np.full(n, 1e-6), np.full(n, 1e-3), [1e-3, 1e-2, 10.0, 1e-2, 1.0, 1.0]])
    eps = 1e-6 * np.maximum(np.abs(z), typical)
    cols = []
    for i in range(z.size):
        e = np.zeros_like(z)
        e[i] = eps[i]
        cols.append((one_step(model, z + e, t, dt, ordering) - one_step(model, z - e, t, dt, ordering))
                    / (2 * eps[i]))
    return np.column_stack(cols)


def spectral_radius(model, z: np.ndarray, t: float, dt: float, ordering: str) -> float:
    """Largest |eigenvalue| of the one-step map: > 1 means a perturbation grows every step."""
    return float(np.max(np.abs(np.linalg.eigvals(step_jacobian(model, z, t, dt, ordering)))))
