"""Two-way coupled cam drive (issue 5): the cam speed answers the follower's force, so the loop closes.

    python -m scenarios.two_way [--short] [--out results/two_way] [--replot]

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
dip (the shaft slows from 314 to 229.7 rad/s at mid-rise and overshoots to 394.6 rad/s as the decelerating
follower gives its energy back). The rod has 2 % modal damping (``DAMPING``: why, see there).

Delivers (a) a monolithic reference (one ODE for (q, y, theta, omega), scipy DOP853 at rtol 1e-8), over
two cam revolutions (T_REF; the motor brings the speed back each revolution, to 371 rad/s at theta = 0,
and the second revolution is the periodic state: that speed repeats to 0.03 %); (b) the co-simulation
error against it over 0-T_END for Jacobi and Gauss-Seidel (cam first) with its observed order; (c) the
measured stability limit of each ordering: bisection on dt over FMU runs of REVOLUTIONS revolutions,
"stable" when the run's departure from periodicity (:func:`departures`: the change of omega(theta) from
one revolution to the next) does not grow from revolution to revolution (:func:`is_periodic`); (d) the
predicted limit: the first dt where the largest non-trivial Floquet multiplier of the scheme (of the
monodromy of its one-step map linearised along the monolithic periodic revolution, :func:`monodromy`)
exceeds 1; (e) CSV, summary.json and a chart.

Both (c) and (d) ask the same question, whether a perturbation of the discrete co-simulation grows from one
revolution to the next. Measured (FMU runs, bisection to 2 %) over predicted (bisection to 2 %): Jacobi
50.3 / 49.5 us = 1.02, Gauss-Seidel 93.0 / 92.3 us = 1.01. The earlier criteria (spectral radius of
frozen-time one-step maps against an error > 100 % within 10 ms) answered different questions and differed
by 1.4-1.7x (59.9 / 36.1 us and 94.5 / 66.0 us).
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
from scipy.interpolate import CubicSpline

from fsm_core import BaseState, BeamSystem, CamDrive, CamProfile, Simulation, discretise, equilibrium, outputs
from fsm_core.base import BasePiece
from fsm_core.fixed_step import RK4, explicit_rk_step

from .paper_core import PAPER_SPEC

OMEGA_SET = 100.0 * math.pi                 # [rad/s], the paper's cam speed
J, C_M = 5e-5, 0.025                        # [kg.m2], [N.m.s/rad]: see the module docstring
N_SEGMENTS = 10
# The rod's modal damping ratio (stiffness-proportional, README "Damping"). Undamped (0), the explicit
# exchange makes the rod's neutral modes grow at every step size (spectral radius 1.0004-1.002 at 5 us,
# 1.007-1.010 at 10 us, measured at 3-6 ms with step_jacobian), so there is no sharp limit to find; 2 %,
# within the 0.5-2 % usual for a steel rod with joints, damps them and leaves the coupling instability.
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
UNSTABLE_ERROR = 1.0                        # an error above 100 % of the peak counts as unstable (10 ms runs)
REV_TIME = 21.5e-3                          # [s] run time per cam revolution (the first takes 21.1 ms, then 20.7)
REVOLUTIONS = 5                             # stability runs: 5 revolutions, growth fitted over d_2..d_4
DEPARTURE_FLOOR = 1e-4                      # departures below 1e-4 omega_set count as periodic (see is_periodic)
# A stable scheme need not settle to an exactly periodic run: a revolution is not a whole number of steps
# (229.8 at 90 us), so each revolution meets the cam with another step phase and the departures settle to a
# plateau (about 1 % of omega_set just below the Gauss-Seidel limit), whose fitted growth scatters about 1
# (0.87-1.07 measured there). Growth counts from 1.25 per revolution; the multiplier is so steep in dt that
# 1 and 1.25 are about 1 % of dt apart or less (Jacobi 1.01 at 49.5 us, 6.7 at 52.2 us; Gauss-Seidel 0.83 at
# 92.3 us, 2.2 at 92.8 us).
GROWTH_LIMIT = 1.25
T_REF = 44e-3                               # [s] monolithic reference: two revolutions (the second is periodic)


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
    """Finite-run criterion of the 10 ms runs (kept for the error study): the run reached t_end without a
    refused step and every error is within UNSTABLE_ERROR. Not the stability limit: see :func:`is_periodic`."""
    if failure or rows["time"][-1] < t_end - 2 * (rows["time"][1] - rows["time"][0]):
        return False
    return max(errors(rows, ref, sol).values()) <= UNSTABLE_ERROR


def departures(rows: dict) -> np.ndarray:
    """d_k, k = 1, 2, ...: max over revolution k of |omega(theta) - omega(theta - 2 pi)| / omega_set, the
    change of the shaft speed from one revolution to the next at the same cam angle (so a phase drift does
    not count); omega(theta - 2 pi) is a cubic spline through the whole run. Only complete revolutions."""
    theta, omega = rows["cam.theta"], rows["cam.omega"]
    if len(theta) < 4 or np.any(np.diff(theta) <= 0):
        return np.array([])
    spline = CubicSpline(theta, omega)
    k = np.floor(theta / (2 * math.pi)).astype(int)
    return np.array([np.max(np.abs(omega[k == r] - spline(theta[k == r] - 2 * math.pi))) / OMEGA_SET
                     for r in range(1, k[-1])])


def growth_per_revolution(d: np.ndarray) -> float:
    """Measured Floquet multiplier: exp(slope) of ln d_k against k over k >= 2 (d_1 still holds the start
    transient: the shaft starts at omega_set, the periodic state passes theta = 0 at 371 rad/s)."""
    k = np.arange(2, len(d) + 1)
    return float(np.exp(np.polyfit(k, np.log(np.maximum(d[1:], 1e-300)), 1)[0]))


def is_periodic(rows: dict, failure, revolutions: int = REVOLUTIONS) -> bool:
    """Stable in the Floquet sense: the run covered ``revolutions`` cam revolutions without a refused step
    or divergence, and its departure from periodicity does not grow from revolution to revolution
    (growth_per_revolution <= GROWTH_LIMIT) unless it stays below DEPARTURE_FLOOR (settled to the spline's
    accuracy)."""
    d = departures(rows)
    if failure or len(d) < revolutions - 1:
        return False
    return bool(d[-1] < DEPARTURE_FLOOR or growth_per_revolution(d[:revolutions - 1]) <= GROWTH_LIMIT)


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

# ---------------------------------------------------------------- (d') Floquet multiplier of the scheme
#
# The coupled scene is autonomous and, under the motor, settles to a periodic motion of one cam revolution
# (period 20.7 ms). The question both sides answer: does a perturbation of the co-simulation grow from one
# revolution to the next? Theory: the monodromy M = J_{N-1} ... J_1 J_0 of the scheme's one-step map,
# linearised along the monolithic periodic solution at t_j = t_0 + j dt, N = round(T / dt) steps; its
# eigenvalues are the discrete Floquet multipliers (Floquet theory of maps: Nayfeh & Balachandran, Applied
# Nonlinear Dynamics, Wiley 1995, sec. 7.1-7.2). An autonomous system's monodromy has the trivial multiplier 1
# (a shift along the orbit, the cam phase); the others are small for small steps (at 10 us 0.0065 Jacobi,
# 0.0015 Gauss-Seidel: motor and rod damping), so the scheme is stable iff the largest non-trivial one is
# below 1.

def beam_step_map(model, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The beam's step as an affine map (the axial rod is linear): (B_x, B_u, f) with
    d(q, y, x_b, v_b, a_b)(t + dt) = B_x d(q, y, x_b, v_b, a_b)(t) + B_u d(x_in, v_in, a_in), shapes
    (2n + 3, 2n + 3) and (2n + 3, 3), and dF_base = f . d(q, y, x_b, v_b, a_b), shape (2n + 3,) [N per unit].
    (x_b, v_b, a_b) is the running base input: a new input that differs from it is a jump (impulsive Kane)."""
    n = model.n_dof
    scale = np.concatenate([np.full(n, 1e-6), np.full(n, 1e-3), [1e-3, 1e-2, 10.0], [1e-3, 1e-2, 10.0]])

    def step(w):
        sim = Simulation(model, BasePiece(0.0, BaseState(*w[2 * n:2 * n + 3]), "taylor"), q0=w[:n],
                         y0=w[n:2 * n], integrator="exact")
        F = sim.scalars()["F_base"]
        sim.set_input(*w[2 * n + 3:])
        sim.step_to(dt)
        b = sim.system.base(sim.t)
        return np.concatenate([sim.q, sim.y, [b.x, b.v, b.a, F]])
    cols = [(step(e) - step(-e)) / (2 * h) for h, e in zip(scale, np.diag(scale))]
    M = np.column_stack(cols)                             # exact up to rounding: the map is affine
    return M[:-1, :2 * n + 3], M[:-1, 2 * n + 3:], M[-1, :2 * n + 3]


def cam_output_jacobian(drive: CamDrive, theta: float, omega: float, F: float) -> np.ndarray:
    """d(s, v, a) / d(theta, omega, F) of the drive's outputs (module docstring of fsm_core.cam_drive:
    v = s' omega, a = s'' omega^2 + s' omega_dot, J omega_dot = c_m (omega_set - omega) - F s'), shape (3, 3)."""
    s, ds, d2s, d3s = (float(x) for x in drive.profile.follower(theta))
    omega_dot = (drive.c_m * (drive.omega_set - omega) - F * ds) / drive.J
    return np.array([[ds, 0.0, 0.0], [d2s * omega, ds, 0.0],
                     [d3s * omega**2 + d2s * omega_dot - ds * F * d2s / drive.J,
                      2 * d2s * omega - ds * drive.c_m / drive.J, -ds * ds / drive.J]])


def _cam_steps(drive: CamDrive, theta, omega, F, dt: float, n) -> tuple[np.ndarray, np.ndarray]:
    """CamDrive.step vectorised over K states (its RK4, n[k] substeps of dt / n[k], F held), (theta, omega)."""
    K = len(n)

    def rhs(t, x):
        return np.concatenate(drive.rates(x[:K], x[K:], F))

    x, h, live = np.concatenate([theta, omega]).astype(float), np.tile(dt / n, 2), np.tile(n, 2)
    for j in range(int(n.max())):
        x = np.where(j < live, explicit_rk_step(rhs, 0.0, x, h, rhs(0.0, x), RK4), x)
    return x[:K], x[K:]


def cam_step_jacobians(drive: CamDrive, theta, omega, F, dt: float):
    """d(theta, omega)(t + dt) / d(theta, omega, F) of CamDrive steps from K states, shape (K, 2, 3), by
    central differences (relative 1e-6), with each state's substep count from CamDrive.substep; and the
    stepped (theta, omega), each shape (K,)."""
    n, probe = [], CamDrive(drive.profile, drive.J, drive.c_m, drive.omega_set)   # leaves ``drive`` as it is
    for a, w, f in zip(theta, omega, F):
        probe.load_state({"t": 0.0, "theta": float(a), "omega": float(w), "F": float(f)})
        n.append(math.ceil(dt / probe.substep(float(f))))
    n, x0 = np.array(n), np.stack([theta, omega, F], axis=1)
    h = 1e-6 * np.maximum(np.abs(x0), [1e-2, 1.0, 1.0])
    P = np.empty((len(n), 2, 3))
    for i in range(3):
        e = np.zeros_like(x0)
        e[:, i] = h[:, i]
        plus, minus = _cam_steps(drive, *(x0 + e).T, dt, n), _cam_steps(drive, *(x0 - e).T, dt, n)
        P[:, :, i] = np.stack([(p - m) / (2 * h[:, i]) for p, m in zip(plus, minus)], axis=1)
    return P, _cam_steps(drive, theta, omega, F, dt, n)


def scheme_jacobian(beam: tuple, P: np.ndarray, U: np.ndarray, ordering: str) -> np.ndarray:
    """d z(t + dt) / d z(t) of :func:`one_step`, shape (2n + 6, 2n + 6), from the beam's affine map ``beam``
    (:func:`beam_step_map`), the cam step's P = d(theta', omega')/d(theta, omega, F_new), shape (2, 3), and
    U = d(s, v, a)/d(theta, omega, F) at the point the beam reads (Jacobi: at t with the held F; Gauss-Seidel:
    at t + dt with F_new). F_new = f . x is the beam's force at t; z = (x = (q, y, x_b, v_b, a_b), theta,
    omega, F_held)."""
    Bx, Bu, f = beam
    m = Bx.shape[0]
    Jz = np.zeros((m + 3, m + 3))
    Jz[m:m + 2, :m] = np.outer(P[:, 2], f)                 # the cam takes F_new = f . x
    Jz[m:m + 2, m:m + 2] = P[:, :2]
    Jz[m + 2, :m] = f                                     # and holds it
    if ordering == "jacobi":                              # the beam reads u(theta, omega, F_held) at t
        Jz[:m, :m] = Bx
        Jz[:m, m:] = Bu @ U
    else:                                                 # the beam reads u(theta', omega', F_new)
        Jz[:m, :m] = Bx + Bu @ np.outer(U[:, :2] @ P[:, 2] + U[:, 2], f)
        Jz[:m, m:m + 2] = Bu @ U[:, :2] @ P[:, :2]
    return Jz


def reference_track(ref: Monolithic, sol, revolution: int, step: float = 2e-6) -> dict:
    """The monolithic solution over cam revolution ``revolution`` (theta from 2 pi r to 2 pi (r + 1)):
    {"t0", "period" [s], and cubic splines "theta", "omega", "F_base" of t}, sampled every ``step`` [s]
    (F_base's fastest content, the rod's 1.3 kHz mode, gets 390 samples a period)."""
    t = np.arange(0.0, sol.t[-1], 5e-5)
    theta = sol.sol(t)[-2]
    t0, t1 = (float(np.interp(2 * math.pi * r, theta, t)) for r in (revolution, revolution + 1))
    grid = np.arange(max(0.0, t0 - 2e-4), min(sol.t[-1], t1 + 2e-4), step)
    r = ref.sample(sol, grid)
    return {"t0": t0, "period": t1 - t0, **{k: CubicSpline(grid, r[k]) for k in ("theta", "omega", "F_base")}}


def monodromy(model, drive: CamDrive, track: dict, dt: float, ordering: str) -> np.ndarray:
    """M = J_{N-1} ... J_0 of the scheme linearised along ``track`` at t_j = t0 + j dt, N = round(T / dt),
    shape (2n + 6, 2n + 6). The held force at t_j is the track's F_base(t_j - dt), the one the scheme holds."""
    t = track["t0"] + dt * np.arange(int(round(track["period"] / dt)))
    theta, omega, F = (track[k](t) for k in ("theta", "omega", "F_base"))
    held = track["F_base"](np.maximum(t - dt, 0.0))
    beam = beam_step_map(model, dt)
    P, (theta1, omega1) = cam_step_jacobians(drive, theta, omega, F, dt)
    M = np.eye(beam[0].shape[0] + 3)
    for j in range(len(t)):
        U = (cam_output_jacobian(drive, theta[j], omega[j], held[j]) if ordering == "jacobi" else
             cam_output_jacobian(drive, theta1[j], omega1[j], F[j]))
        M = scheme_jacobian(beam, P[j], U, ordering) @ M
    return M


def floquet_multiplier(M: np.ndarray) -> tuple[float, float]:
    """(largest |multiplier| without the trivial one, the trivial one): the trivial multiplier is the
    eigenvalue nearest to 1 (the phase shift; if another one is as near, either leaves a maximum near 1)."""
    lam = np.linalg.eigvals(M)
    i = int(np.argmin(np.abs(lam - 1.0)))
    return float(np.max(np.abs(np.delete(lam, i)))), float(abs(lam[i]))


def predicted_limit(radius, steps, rel: float = 0.02) -> tuple[float, list]:
    """First step where ``radius(dt)`` exceeds 1: scanned over ``steps`` (increasing), then bisected in
    log dt to ``rel``. Returns (limit [s], [(dt, radius)] of every evaluation)."""
    seen = [(dt, radius(dt)) for dt in steps]
    above = [i for i, (_, r) in enumerate(seen) if r > 1.0]
    if not above or above[0] == 0:
        return float("nan"), seen
    lo, hi = seen[above[0] - 1][0], seen[above[0]][0]
    while hi / lo > 1 + rel:
        mid = math.sqrt(lo * hi)
        r = radius(mid)
        seen.append((mid, r))
        lo, hi = (mid, hi) if r <= 1.0 else (lo, mid)
    return math.sqrt(lo * hi), sorted(seen)


def floquet_limit(model, drive: CamDrive, track: dict, ordering: str, steps, rel: float = 0.02):
    """(predicted limit [s], [(dt, largest non-trivial multiplier)]): the first dt where it exceeds 1."""
    return predicted_limit(lambda dt: floquet_multiplier(monodromy(model, drive, track, dt, ordering))[0],
                           steps, rel)


# ---------------------------------------------------------------- the study

FULL = {"error_steps": (2.5e-6, 5e-6, 1e-5, 2e-5, 4e-5), "scan": tuple(np.geomspace(2e-5, 2e-4, 13)),
        "rel": 0.02, "bracket": (3e-5, 1.6e-4), "track_step": 5e-6}
SHORT = {"error_steps": (1e-5, 2e-5, 4e-5), "scan": tuple(np.geomspace(2e-5, 1.6e-4, 7)), "rel": 0.1,
         "bracket": (3e-5, 1.6e-4), "track_step": 5e-6}


def order(steps, errs) -> float:
    """Observed order: slope of log(error) against log(step), least squares."""
    return float(np.polyfit(np.log(steps), np.log(errs), 1)[0])


def _ensure_fmus(dist: Path, log) -> None:
    import build_fmu
    for model in ("FiniteSegmentBeam", "CamDrive"):
        if not build_fmu.is_current(model, dist):
            log(f"building {build_fmu.build(model, dist)}")


def error_study(dist: Path, ref: Monolithic, sol, steps, log=print) -> dict:
    """(b): errors of both orderings at each step over 0-T_END, their orders and wall times."""
    out = {}
    for ordering in ORDERINGS:
        runs = []
        for dt in steps:
            rows, failure, wall = run_fmu(dist, ordering, dt)
            e = errors(rows, ref, sol)
            runs.append({"dt": dt, "failure": failure, "wall_time_s": wall, **e})
            log(f"{ordering:12s} dt = {dt:.3g} s: " + ", ".join(f"{k} {v:.3g}" for k, v in e.items())
                + f" ({wall:.1f} s)")
        orders = {k: order(steps, [r[k] for r in runs]) for k in SIGNALS}
        out[ordering] = {"runs": runs, "orders": orders}
    return out


def periodic_probe(run, dt: float, revolutions: int = REVOLUTIONS) -> dict:
    """One measurement: ``run(dt, t_end)`` -> (rows, failure, wall) over ``revolutions`` revolutions; its
    departures d_k, measured growth per revolution, and the verdict of :func:`is_periodic`."""
    rows, failure, wall = run(dt, revolutions * REV_TIME)
    d = departures(rows)
    growth = growth_per_revolution(d[:revolutions - 1]) if not failure and len(d) >= revolutions - 1 else None
    return {"dt": dt, "stable": is_periodic(rows, failure, revolutions), "growth_per_revolution": growth,
            "departures": d.tolist(), "failure": failure, "wall_time_s": wall}


def limit_study(run, lo: float, hi: float, rel: float, log=print) -> dict:
    """(c): the largest step of each ordering whose periodic departure does not grow, bisected over runs of
    REVOLUTIONS revolutions; ``run(ordering, dt, t_end)`` -> (rows, failure, wall) (FMUs or core)."""
    out = {}
    for ordering in ORDERINGS:
        probes = []

        def stable(dt):
            probes.append(periodic_probe(lambda h, t_end: run(ordering, h, t_end), dt))
            p = probes[-1]
            log(f"  {ordering} dt = {dt:.4g} s: growth/rev {p['growth_per_revolution']}, failure {p['failure']}")
            return p["stable"]
        start = time.perf_counter()
        ok, bad = bisect_limit(stable, lo, hi, rel, lambda *_: None)
        out[ordering] = {"largest_stable_s": ok, "smallest_unstable_s": bad, "limit_s": math.sqrt(ok * bad),
                         "probes": sorted(probes, key=lambda p: p["dt"]), "wall_time_s": time.perf_counter() - start}
        log(f"{ordering}: measured limit {math.sqrt(ok * bad):.4g} s")
    return out


def prediction_study(ref: Monolithic, sol, cfg: dict, log=print) -> dict:
    """(d): the largest non-trivial Floquet multiplier against dt along the monolithic revolution 1 (the
    periodic state), and its first crossing of 1, per ordering."""
    start = time.perf_counter()
    track = reference_track(ref, sol, 1, cfg["track_step"])
    out = {"track_t0_s": track["t0"], "period_s": track["period"], "track_wall_time_s": time.perf_counter() - start}
    for ordering in ORDERINGS:
        start = time.perf_counter()
        limit, seen = floquet_limit(ref.model, ref.drive, track, ordering, cfg["scan"], cfg["rel"])
        out[ordering] = {"predicted_limit_s": limit, "multiplier": [[dt, r] for dt, r in seen],
                         "wall_time_s": time.perf_counter() - start}
        log(f"{ordering}: Floquet multiplier crosses 1 at {limit:.4g} s ({time.perf_counter() - start:.1f} s)")
    return out


def study(out: Path, short: bool = False, dist: Path = Path("dist"), plot: bool = True, log=print) -> dict:
    """Run (a)-(e) and write two_way_errors.csv, two_way_floquet.csv, two_way_probes.csv, summary.json and
    two_way_coupling.png."""
    cfg = SHORT if short else FULL
    out.mkdir(parents=True, exist_ok=True)
    _ensure_fmus(dist, log)
    ref = Monolithic(beam_model(), make_drive())
    start = time.perf_counter()
    sol = ref.solve(T_REF)
    mono_wall = time.perf_counter() - start
    log(f"monolithic reference over {T_REF * 1e3:g} ms: {sol.nfev} evaluations, {mono_wall:.1f} s")
    errs = error_study(dist, ref, sol, cfg["error_steps"], log)
    pred = prediction_study(ref, sol, cfg, log)
    limits = limit_study(lambda o, dt, t_end: run_fmu(dist, o, dt, t_end), *cfg["bracket"], cfg["rel"], log)
    summary = _summary(ref, sol, mono_wall, errs, limits, pred, short)
    _write_csv(out, errs, pred, limits)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if plot:
        _plot(out / "two_way_coupling.png", errs, limits, pred)
    return summary


def _summary(ref, sol, mono_wall, errs, limits, pred, short) -> dict:
    r = ref.sample(sol, np.linspace(0.0, T_REF, 441))
    return {
        "short": short, "t_end_s": T_END, "J_kg_m2": J, "c_m_N_m_s_per_rad": C_M, "omega_set_rad_per_s": OMEGA_SET,
        "n_segments": N_SEGMENTS, "damping_ratio": DAMPING, "cam": CAM, "revolutions": REVOLUTIONS,
        "rod_mass_kg": float(ref.model.mass.sum()),
        "reflected_mass_at_mid_rise_kg": J / (2 * CAM["rise"] / math.pi) ** 2,
        "reference": {"method": "DOP853", "rtol": REF_RTOL, "t_end_s": T_REF, "evaluations": int(sol.nfev),
                      "wall_time_s": mono_wall, "period_s": pred["period_s"],
                      "omega_min_rad_per_s": float(r["omega"].min()), "omega_max_rad_per_s": float(r["omega"].max()),
                      "F_base_min_N": float(r["F_base"].min()), "F_base_max_N": float(r["F_base"].max())},
        "errors": errs,
        "stability": {o: {**limits[o], "predicted_limit_s": pred[o]["predicted_limit_s"],
                          "measured_over_predicted": limits[o]["limit_s"] / pred[o]["predicted_limit_s"]}
                      for o in ORDERINGS},
        "prediction": pred,
    }


def _write_csv(out: Path, errs: dict, pred: dict, limits: dict) -> None:
    with (out / "two_way_errors.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["ordering", "dt [s]", *(f"error {k} [1]" for k in SIGNALS), "wall time [s]", "failure"])
        for o in ORDERINGS:
            for r in errs[o]["runs"]:
                w.writerow([o, r["dt"], *(r[k] for k in SIGNALS), r["wall_time_s"], r["failure"] or ""])
    with (out / "two_way_floquet.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["ordering", "dt [s]", "largest non-trivial Floquet multiplier per revolution [1]"])
        for o in ORDERINGS:
            w.writerows([o, dt, r] for dt, r in pred[o]["multiplier"])
    with (out / "two_way_probes.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["ordering", "dt [s]", "stable", "measured growth per revolution [1]",
                    *(f"departure d_{k} [1]" for k in range(1, REVOLUTIONS)), "failure"])
        for o in ORDERINGS:
            for p in limits[o]["probes"]:
                d = (p["departures"] + [""] * REVOLUTIONS)[:REVOLUTIONS - 1]
                w.writerow([o, p["dt"], p["stable"], p["growth_per_revolution"] or "", *d, p["failure"] or ""])


def _plot(path: Path, errs: dict, limits: dict, pred: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax_e, ax_r) = plt.subplots(1, 2, figsize=(14.5, 4.8))
    for o, color in zip(ORDERINGS, ("C0", "C1")):
        runs = errs[o]["runs"]
        dts = [r["dt"] * 1e6 for r in runs]
        for k, style in zip(SIGNALS, ("-o", "--s", ":^")):
            ax_e.loglog(dts, [r[k] for r in runs], style, color=color, ms=4,
                        label=f"{o}, {k} (order {errs[o]['orders'][k]:.2f})")
        mult = np.array(pred[o]["multiplier"])
        ax_r.loglog(mult[:, 0] * 1e6, mult[:, 1], "-", color=color, lw=1.5, label=f"{o}: Floquet multiplier (theory)")
        probes = limits[o]["probes"]
        grown = [(p["dt"] * 1e6, p["growth_per_revolution"]) for p in probes if p["growth_per_revolution"]]
        failed = [p["dt"] * 1e6 for p in probes if p["growth_per_revolution"] is None]
        if grown:
            ax_r.loglog(*zip(*grown), "o", color=color, ms=5, mfc="none", label=f"{o}: measured growth / revolution")
        if failed:
            ax_r.loglog(failed, [1e4] * len(failed), "x", color=color, ms=6, label=f"{o}: run diverged")
        p_lim, m_lim = pred[o]["predicted_limit_s"] * 1e6, limits[o]["limit_s"] * 1e6
        ax_r.axvline(p_lim, color=color, ls=":", lw=1.2, label=f"{o}: predicted {p_lim:.1f} µs")
        ax_r.axvline(m_lim, color=color, ls="--", lw=1.2,
                     label=f"{o}: measured {m_lim:.1f} µs (ratio {m_lim / p_lim:.2f})")
    ax_e.set_xticks(dts, [f"{d:g}" for d in dts])
    ax_e.minorticks_off()
    ax_r.axhline(1.0, color="k", lw=0.8)
    ax_e.set_xlabel("communication step dt [µs]")
    ax_e.set_ylabel("max |co-sim − monolithic| / peak [1]")
    ax_e.set_title("Error against the monolithic reference (0–10 ms)", fontsize=10)
    ax_e.legend(fontsize=7)
    ax_r.set_xlabel("communication step dt [µs]")
    ax_r.set_ylabel("growth of a perturbation per cam revolution [1]")
    ax_r.set_title(f"Stability: Floquet multiplier vs. FMU runs of {REVOLUTIONS} revolutions", fontsize=10)
    ax_r.set_ylim(1e-4, 3e4)
    ticks = [20, 30, 50, 70, 100, 150, 200]
    ax_r.set_xticks(ticks, [str(t) for t in ticks])
    ax_r.minorticks_off()
    ax_r.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle(f"Two-way cam drive: J = {J:g} kg·m², c_m = {C_M:g} N·m·s/rad, paper rod N = {N_SEGMENTS}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--short", action="store_true", help="the CI version: fewer steps, coarser bisection")
    parser.add_argument("--out", type=Path, default=Path("results/two_way"))
    parser.add_argument("--dist", type=Path, default=Path("dist"), help="where the FMUs are (built if stale)")
    parser.add_argument("--replot", action="store_true", help="redraw the chart from OUT/summary.json")
    args = parser.parse_args(argv)
    if args.replot:
        s = json.loads((args.out / "summary.json").read_text())
        _plot(args.out / "two_way_coupling.png", s["errors"], s["stability"], s["prediction"])
        return 0
    start = time.perf_counter()
    s = study(args.out, args.short, args.dist)
    for o in ORDERINGS:
        st = s["stability"][o]
        print(f"{o}: stable limit {st['limit_s'] * 1e6:.2f} µs measured, {st['predicted_limit_s'] * 1e6:.2f} µs "
              f"predicted (ratio {st['measured_over_predicted']:.3f}); orders " +
              ", ".join(f"{k} {v:.2f}" for k, v in s["errors"][o]["orders"].items()))
    print(f"wrote {args.out} in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
