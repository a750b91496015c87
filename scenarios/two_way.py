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


def frozen_growth(ref: Monolithic, sol, t: float) -> float:
    """Largest real part [1/s] of the eigenvalues of the monolithic ODE linearised at sol(t): the rate at
    which the physics itself lets a perturbation grow (F s'' < 0 is a negative stiffness in theta)."""
    z = sol.sol(t)
    scale = np.concatenate([np.full(ref.model.n_dof, 1e-6), np.full(ref.model.n_dof, 1e-3), [1e-2, 1e-2]])
    eps = 1e-6 * np.maximum(np.abs(z), scale)
    A = np.column_stack([(ref.rhs(t, z + e) - ref.rhs(t, z - e)) / (2 * e[i])
                         for i, e in enumerate(np.diag(eps))])
    return float(np.max(np.linalg.eigvals(A).real))


def numerical_radius(ref: Monolithic, sol, points: dict, dt: float, ordering: str) -> float:
    """max over the operating points of rho(one-step map) / max(1, exp(sigma dt)): above 1 the scheme makes a
    perturbation grow faster than the frozen physics does. ``points`` maps t to (scheme state, sigma)."""
    return max(spectral_radius(ref.model, z, t, dt, ordering) / max(1.0, math.exp(sigma * dt))
               for t, (z, sigma) in points.items())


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


def horizon_growth(ref: Monolithic, sol, grid: dict, dt: float, ordering: str) -> float:
    """ln of the growth of a perturbation over the run by the frozen maps: sum over the steps of
    ln(numerical radius), as (1/dt) times the trapezoidal integral of ln(radius(t)) over the points of
    ``grid`` (t -> (scheme state, sigma)), spread over [0, T_END] (ln radius = 0 at both ends: s' = 0)."""
    ts = [0.0, *grid, T_END]
    ln_r = [0.0, *(math.log(numerical_radius(ref, sol, {t: grid[t]}, dt, ordering)) for t in grid), 0.0]
    return float(np.trapezoid(ln_r, ts) / dt)


def horizon_limit(ref: Monolithic, sol, grid: dict, ordering: str, error_per_step: float, steps, rel: float):
    """Finite-run prediction: the first step where the coupling error, error_per_step * dt (first order,
    from the error study), times the run's growth exp(horizon_growth) reaches UNSTABLE_ERROR."""
    excess = lambda dt: math.exp(horizon_growth(ref, sol, grid, dt, ordering)) * error_per_step * dt / UNSTABLE_ERROR
    return predicted_limit(excess, steps, rel)


# ---------------------------------------------------------------- the study

FULL = {"error_steps": (2.5e-6, 5e-6, 1e-5, 2e-5, 4e-5), "points": (3e-3, 4.5e-3, 6e-3, 7.5e-3),
        "scan": tuple(np.geomspace(5e-6, 2e-4, 14)), "rel": 0.02,
        "horizon": tuple(np.linspace(1e-3, 9e-3, 9)), "horizon_scan": tuple(np.geomspace(2e-5, 2e-4, 7))}
SHORT = {"error_steps": (1e-5, 2e-5, 4e-5), "points": (3e-3, 6e-3),
         "scan": tuple(np.geomspace(1e-5, 1.6e-4, 5)), "rel": 0.1, "horizon": None}


def order(steps, errs) -> float:
    """Observed order: slope of log(error) against log(step), least squares."""
    return float(np.polyfit(np.log(steps), np.log(errs), 1)[0])


def _ensure_fmus(dist: Path, log) -> None:
    import build_fmu
    for model in ("FiniteSegmentBeam", "CamDrive"):
        if not build_fmu.is_current(model, dist):
            log(f"building {build_fmu.build(model, dist)}")


def error_study(dist: Path, ref: Monolithic, sol, steps, log=print) -> dict:
    """(b): errors of both orderings at each step, their orders and wall times."""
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


def limit_study(dist: Path, ref: Monolithic, sol, lo: float, hi: float, rel: float, log=print) -> dict:
    """(c): the largest stable step of each ordering, bisected over FMU runs."""
    out = {}
    for ordering in ORDERINGS:
        def stable(dt):
            rows, failure, _ = run_fmu(dist, ordering, dt)
            return is_stable(rows, failure, ref, sol)
        start = time.perf_counter()
        log(f"{ordering}: bisecting the stable step in [{lo:g}, {hi:g}] s")
        ok, bad = bisect_limit(stable, lo, hi, rel, log)
        out[ordering] = {"largest_stable_s": ok, "smallest_unstable_s": bad, "limit_s": math.sqrt(ok * bad),
                         "wall_time_s": time.perf_counter() - start}
    return out


def prediction_study(ref: Monolithic, sol, cfg: dict, errs: dict, log=print) -> dict:
    """(d): the numerical spectral radius against dt and its first crossing of 1, per ordering; with
    cfg["horizon"] also the finite-run prediction of :func:`horizon_limit`."""
    points = {t: (reference_state(ref, sol, t), frozen_growth(ref, sol, t)) for t in cfg["points"]}
    log("frozen physical growth rates [1/s]: " + ", ".join(f"t = {t * 1e3:g} ms: {s:.1f}"
                                                           for t, (_, s) in points.items()))
    out = {"points_s": list(points), "sigma_per_s": [s for _, s in points.values()]}
    for ordering in ORDERINGS:
        start = time.perf_counter()
        limit, seen = predicted_limit(lambda dt: numerical_radius(ref, sol, points, dt, ordering), cfg["scan"],
                                      cfg["rel"])
        out[ordering] = {"predicted_limit_s": limit, "radius": [[dt, r] for dt, r in seen],
                         "wall_time_s": time.perf_counter() - start}
        log(f"{ordering}: predicted limit {limit:.4g} s ({time.perf_counter() - start:.1f} s)")
        if cfg.get("horizon"):
            out[ordering].update(_horizon(ref, sol, cfg, errs[ordering]["runs"], ordering, log))
    return out


def _horizon(ref, sol, cfg, runs, ordering, log) -> dict:
    """The finite-run prediction, with the first-order error constant of the smallest step."""
    start = time.perf_counter()
    grid = {t: (reference_state(ref, sol, t), frozen_growth(ref, sol, t)) for t in cfg["horizon"]}
    per_step = max(runs[0][k] for k in SIGNALS) / runs[0]["dt"]
    limit, seen = horizon_limit(ref, sol, grid, ordering, per_step, cfg["horizon_scan"], 0.05)
    log(f"{ordering}: finite-run prediction {limit:.4g} s ({time.perf_counter() - start:.1f} s)")
    return {"horizon_limit_s": limit, "error_per_step_per_s": per_step,
            "horizon_excess": [[dt, r] for dt, r in seen], "horizon_wall_time_s": time.perf_counter() - start}


def study(out: Path, short: bool = False, dist: Path = Path("dist"), plot: bool = True, log=print) -> dict:
    """Run (a)-(e) and write two_way_errors.csv, two_way_radius.csv, summary.json and two_way_coupling.png."""
    cfg = SHORT if short else FULL
    out.mkdir(parents=True, exist_ok=True)
    _ensure_fmus(dist, log)
    ref = Monolithic(beam_model(), make_drive())
    start = time.perf_counter()
    sol = ref.solve(T_END)
    mono_wall = time.perf_counter() - start
    log(f"monolithic reference: {sol.nfev} evaluations, {mono_wall:.1f} s")
    errs = error_study(dist, ref, sol, cfg["error_steps"], log)
    pred = prediction_study(ref, sol, cfg, errs, log)
    lo, hi = cfg["error_steps"][-1], 4 * max(cfg["scan"])
    limits = limit_study(dist, ref, sol, lo, hi, cfg["rel"], log)
    summary = _summary(ref, sol, mono_wall, errs, limits, pred, short)
    _write_csv(out, errs, pred)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if plot:
        _plot(out / "two_way_coupling.png", errs, limits, pred)
    return summary


def _summary(ref, sol, mono_wall, errs, limits, pred, short) -> dict:
    r = ref.sample(sol, np.linspace(0.0, T_END, 201))
    return {
        "short": short, "t_end_s": T_END, "J_kg_m2": J, "c_m_N_m_s_per_rad": C_M, "omega_set_rad_per_s": OMEGA_SET,
        "n_segments": N_SEGMENTS, "damping_ratio": DAMPING, "cam": CAM,
        "rod_mass_kg": float(ref.model.mass.sum()), "reflected_mass_at_mid_rise_kg": J / (2 * CAM["rise"] / math.pi) ** 2,
        "reference": {"method": "DOP853", "rtol": REF_RTOL, "evaluations": int(sol.nfev), "wall_time_s": mono_wall,
                      "omega_min_rad_per_s": float(r["omega"].min()), "omega_max_rad_per_s": float(r["omega"].max()),
                      "F_base_min_N": float(r["F_base"].min()), "F_base_max_N": float(r["F_base"].max())},
        "errors": errs,
        "stability": {o: {**limits[o], "predicted_limit_s": pred[o]["predicted_limit_s"],
                          "measured_over_predicted": limits[o]["limit_s"] / pred[o]["predicted_limit_s"],
                          "horizon_limit_s": pred[o].get("horizon_limit_s"),
                          "measured_over_horizon": limits[o]["limit_s"] / pred[o]["horizon_limit_s"]
                          if pred[o].get("horizon_limit_s") else None}
                      for o in ORDERINGS},
        "prediction": pred,
    }


def _write_csv(out: Path, errs: dict, pred: dict) -> None:
    with (out / "two_way_errors.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["ordering", "dt [s]", *(f"error {k} [1]" for k in SIGNALS), "wall time [s]", "failure"])
        for o in ORDERINGS:
            for r in errs[o]["runs"]:
                w.writerow([o, r["dt"], *(r[k] for k in SIGNALS), r["wall_time_s"], r["failure"] or ""])
    with (out / "two_way_radius.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["ordering", "dt [s]", "numerical spectral radius [1]"])
        for o in ORDERINGS:
            w.writerows([o, dt, r] for dt, r in pred[o]["radius"])


def _plot(path: Path, errs: dict, limits: dict, pred: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax_e, ax_r) = plt.subplots(1, 2, figsize=(11, 4.5))
    for o, color in zip(ORDERINGS, ("C0", "C1")):
        runs = errs[o]["runs"]
        dts = [r["dt"] * 1e6 for r in runs]
        for k, style in zip(SIGNALS, ("-o", "--s", ":^")):
            ax_e.loglog(dts, [r[k] for r in runs], style, color=color, ms=4,
                        label=f"{o}, {k} (order {errs[o]['orders'][k]:.2f})")
        radius = np.array(pred[o]["radius"])
        ax_r.semilogx(radius[:, 0] * 1e6, radius[:, 1], "-o", color=color, ms=3, label=f"{o}: linear map")
        ax_r.axvline(pred[o]["predicted_limit_s"] * 1e6, color=color, ls=":", lw=1.2,
                     label=f"{o}: radius = 1 at {pred[o]['predicted_limit_s'] * 1e6:.1f} µs")
        if pred[o].get("horizon_limit_s"):
            ax_r.axvline(pred[o]["horizon_limit_s"] * 1e6, color=color, ls="-.", lw=1,
                         label=f"{o}: finite-run prediction {pred[o]['horizon_limit_s'] * 1e6:.1f} µs")
        ax_r.axvline(limits[o]["limit_s"] * 1e6, color=color, ls="--", lw=1.5,
                     label=f"{o}: measured limit {limits[o]['limit_s'] * 1e6:.1f} µs")
    ax_r.axhline(1.0, color="k", lw=0.8)
    ax_e.set_xlabel("communication step dt [µs]")
    ax_e.set_ylabel("max |co-sim − monolithic| / peak [1]")
    ax_e.set_title("Error against the monolithic reference (0–10 ms)", fontsize=10)
    ax_e.legend(fontsize=7)
    ax_r.set_xlabel("communication step dt [µs]")
    ax_r.set_ylabel("spectral radius of the step map / physical growth [1]")
    ax_r.set_title("Stability: linear step map and FMU runs (bisection)", fontsize=10)
    ax_r.set_ylim(0.9, 1.5)
    ax_r.legend(fontsize=7)
    fig.suptitle(f"Two-way cam drive: J = {J:g} kg·m², c_m = {C_M:g} N·m·s/rad, paper rod N = {N_SEGMENTS}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--short", action="store_true", help="the CI version: fewer steps, coarser bisection")
    parser.add_argument("--out", type=Path, default=Path("results/two_way"))
    parser.add_argument("--dist", type=Path, default=Path("dist"), help="where the FMUs are (built if stale)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    s = study(args.out, args.short, args.dist)
    for o in ORDERINGS:
        st = s["stability"][o]
        print(f"{o}: largest stable step {st['largest_stable_s'] * 1e6:.2f} µs (measured), predicted "
              f"{st['predicted_limit_s'] * 1e6:.2f} µs; orders " +
              ", ".join(f"{k} {v:.2f}" for k, v in s["errors"][o]["orders"].items()))
    print(f"wrote {args.out} in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
