"""Two-way coupled cam drive (issue 5): CamDrive against closed forms, its FMU's statuses, and the coupled
scene's convergence order and stability limit against the monolithic reference and the linear prediction.

Closed forms used:
- F = 0: J omega_dot = c_m (omega_set - omega), so omega = omega_set + (omega0 - omega_set) exp(-t / tau),
  tau = J / c_m, and theta = theta0 + omega_set t + (omega0 - omega_set) tau (1 - exp(-t / tau)).
- c_m = 0, constant F: d/dt (J omega^2 / 2) = -F s'(theta) omega = -F ds/dt, so
  J (omega1^2 - omega0^2) / 2 = -F (s(theta1) - s(theta0)) (energy balance).
- J -> infinity: the speed stays omega_set and the motion is CamProfile's constant-speed law.
"""

import math
import shutil

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import build_fmu
from fsm_core import CamDrive, CamProfile, FsmError
from scenarios import two_way as tw
from scenarios.master import Slave

PROFILE = CamProfile(omega=100 * math.pi, rise_law="cycloidal", return_law="cycloidal")


def drive(J=5e-5, c_m=0.025, omega0=None, F=0.0):
    d = CamDrive(PROFILE, J, c_m, 100 * math.pi, omega0)
    d.set_input(F)
    return d


def run(d, dt, n):
    for _ in range(n):
        d.step(dt)
    return d


# ---------------------------------------------------------------- CamDrive against closed forms

def test_no_load_at_set_speed_stays_there_exactly():
    d = run(drive(F=0.0), 1e-5, 500)
    assert d.omega == 100 * math.pi                       # c_m (omega_set - omega) = 0 exactly
    assert d.theta == pytest.approx(100 * math.pi * 5e-3, rel=1e-13)
    assert d.outputs().torque == 0.0


def test_no_load_relaxes_exponentially_to_the_set_speed():
    J, c_m, w_set, w0 = 5e-5, 0.025, 100 * math.pi, 200.0
    d = run(drive(J, c_m, omega0=w0), 1e-4, 50)           # 5 ms = 2.5 time constants
    tau, t = J / c_m, 5e-3
    assert d.omega == pytest.approx(w_set + (w0 - w_set) * math.exp(-t / tau), rel=1e-11)
    assert d.theta == pytest.approx(w_set * t + (w0 - w_set) * tau * (1 - math.exp(-t / tau)), rel=1e-11)
    assert d.outputs().torque == pytest.approx(c_m * (w_set - d.omega), rel=1e-12)


@pytest.mark.parametrize("F", [300.0, -150.0])
def test_constant_force_energy_balance(F):
    d = drive(J=5e-5, c_m=0.0, F=F)
    s0, w0 = d.outputs().s, d.omega
    run(d, 2e-5, 300)                                     # 6 ms, most of the rise
    s1 = d.outputs().s
    assert 0.5 * d.J * (d.omega**2 - w0**2) == pytest.approx(-F * (s1 - s0), rel=1e-9)


def test_one_step_matches_dop853_and_outputs_follow_the_chain_rule():
    d = drive(F=500.0)
    run(d, 1e-3, 3)                                       # into the rise, s' and s'' nonzero
    theta0, omega0 = d.theta, d.omega
    d.step(1e-3)
    sol = solve_ivp(lambda t, x: d.rates(x[0], x[1], 500.0), (0, 1e-3), [theta0, omega0], method="DOP853",
                    rtol=1e-13, atol=1e-13)
    assert d.theta == pytest.approx(sol.y[0, -1], rel=1e-11)
    assert d.omega == pytest.approx(sol.y[1, -1], rel=1e-10)
    o = d.outputs()
    s, ds, d2s, _ = PROFILE.follower(d.theta)
    omega_dot = (0.025 * (100 * math.pi - d.omega) - 500.0 * ds) / 5e-5      # J omega_dot = c_m (...) - F s'
    assert o.omega_dot == pytest.approx(omega_dot, rel=1e-12)
    assert o.v == pytest.approx(ds * d.omega, rel=1e-12)
    assert o.a == pytest.approx(d2s * d.omega**2 + ds * omega_dot, rel=1e-12)
    h = 1e-6                                              # a = dv/dt: central difference in time
    v = []
    for n in range(3):
        x = drive(F=500.0)
        x.load_state(d.state())
        run(x, h, n)
        v.append(x.outputs().v)
        if n == 1:
            a_mid = x.outputs().a
    assert (v[2] - v[0]) / (2 * h) == pytest.approx(a_mid, rel=1e-6)


def test_huge_inertia_gives_the_constant_speed_law():
    d = drive(J=1e6, c_m=0.0, F=1000.0)               # the largest J allowed: omega drifts by 2e-10
    run(d, 1e-4, 37)
    ref = PROFILE.at(d.t)
    o = d.outputs()
    for name in ("s", "v", "a", "theta"):
        assert getattr(o, name) == pytest.approx(float(getattr(ref, name)), rel=1e-9, abs=1e-12), name


def test_state_round_trip_continues_identically():
    a = run(drive(F=200.0), 1e-5, 100)
    b = drive()
    b.load_state(a.state())
    run(a, 1e-5, 50)
    run(b, 1e-5, 50)
    assert a.state() == b.state()


@pytest.mark.parametrize("kwargs, name", [({"J": 0.0}, "J"), ({"J": -1.0}, "J"), ({"c_m": -0.1}, "c_m"),
                                          ({"J": math.nan}, "J"), ({"omega0": math.inf}, "omega0")])
def test_bad_parameters_name_the_value_and_range(kwargs, name):
    args = {"J": 5e-5, "c_m": 0.025, "omega0": None, **kwargs}
    with pytest.raises(FsmError, match=rf"^{name} = .* is not allowed: it must be a finite number in"):
        CamDrive(PROFILE, args["J"], args["c_m"], 100 * math.pi, args["omega0"])


def test_bad_inputs_are_refused_and_leave_the_state():
    d = drive()
    before = d.state()
    for bad in (math.nan, math.inf, 1e9):
        with pytest.raises(FsmError, match="F_follower = .* is not allowed"):
            d.set_input(bad)
    with pytest.raises(FsmError, match="step_size = -1e-05 is not allowed"):
        d.step(-1e-5)
    assert d.state() == before


# ---------------------------------------------------------------- the FMU

@pytest.fixture(scope="module")
def cam_fmu(tmp_path_factory):
    dest = tmp_path_factory.mktemp("dist_two_way")
    yield build_fmu.build("CamDrive", dest)
    shutil.rmtree(dest, ignore_errors=True)


def _errors(slave):
    return " / ".join(m[2] for m in slave.messages if m[0] >= 3)


def test_fmu_matches_the_core_and_discards_bad_steps(cam_fmu):
    cam = Slave(cam_fmu, "cam", {"J": 5e-5, "c_m": 0.025})
    cam.start(0.0)
    core = drive()
    for k in range(20):
        cam.set("F_follower", 400.0)
        core.set_input(400.0)
        cam.fmu.doStep(k * 1e-4, 1e-4)
        core.step(1e-4)
    got = dict(zip(tw.CAM_OUT, cam.get(list(tw.CAM_OUT))))
    want = core.outputs()._asdict()
    for name in tw.CAM_OUT:
        assert got[name] == pytest.approx(want[name], rel=1e-13, abs=1e-15), name
    state = cam.fmu.getFMUstate()
    for bad, excerpt in ((math.nan, "F_follower = nan N is not allowed"), (1e9, "F_follower = 1000000000.0 N")):
        cam.set("F_follower", bad)
        with pytest.raises(Exception, match=r"status 2 \(discard\)"):
            cam.fmu.doStep(2e-3, 1e-4)
        assert excerpt in _errors(cam)
        assert cam.get(["omega"]) == [pytest.approx(want["omega"], rel=1e-13)]       # the state stayed
    cam.set("F_follower", 400.0)
    with pytest.raises(Exception):
        cam.fmu.doStep(2e-3, 0.0)
    assert "step_size = 0.0 s is not allowed" in _errors(cam)
    cam.fmu.doStep(2e-3, 1e-4)                            # the instance recovered
    after = cam.get(["omega"])
    cam.fmu.setFMUstate(state)
    cam.fmu.doStep(2e-3, 1e-4)
    assert cam.get(["omega"]) == after                    # rollback repeats the step exactly
    cam.stop()


def test_fmu_bad_parameter_is_fatal_with_its_range(cam_fmu):
    cam = Slave(cam_fmu, "cam", {"J": -1.0})
    with pytest.raises(Exception):
        cam.start(0.0)
    assert "J = -1.0 is not allowed: it must be a finite number in (0, 1e+06] kg.m2" in _errors(cam)
    # fmi2Fatal: no further call on this instance, not even fmi2FreeInstance (README "Status policy")


# ---------------------------------------------------------------- the coupled scene

@pytest.fixture(scope="module")
def reference():
    ref = tw.Monolithic(tw.beam_model(), tw.make_drive())
    return ref, ref.solve(tw.T_END)


def test_monolithic_reference_keeps_the_energy_balance(reference):
    """Over the run, the motor's work = change of shaft + rod energy + damper losses + tip-load work; checked
    via the shaft alone: J d(omega^2/2)/dt = tau_m omega - F s' omega, integrated along the solution."""
    ref, sol = reference
    t = np.linspace(0.0, tw.T_END, 401)
    r = ref.sample(sol, t)
    ds = PROFILE.follower(r["theta"])[1]
    power = (tw.C_M * (tw.OMEGA_SET - r["omega"]) - r["F_base"] * ds) * r["omega"]
    work = np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t))
    assert 0.5 * tw.J * (r["omega"][-1]**2 - r["omega"][0]**2) == pytest.approx(work, rel=2e-3)
    assert 200.0 < r["omega"].min() < 0.8 * tw.OMEGA_SET                 # strongly coupled: a deep dip


@pytest.mark.parametrize("ordering", tw.ORDERINGS)
def test_cosimulation_converges_to_the_monolithic_run(reference, ordering):
    ref, sol = reference
    steps = (1e-5, 2e-5)
    errs = [tw.errors(tw.run_core(ordering, dt)[0], ref, sol) for dt in steps]
    for k in tw.SIGNALS:
        assert tw.order(steps, [e[k] for e in errs]) > 0.8, (k, errs)
    assert max(errs[0].values()) < 0.02


def test_stability_limit_against_the_linear_prediction(reference):
    """Jacobi: the largest stable step of the core co-simulation against the first step at which the
    spectral radius of the linearised one-step map exceeds the frozen physical growth. The crossing is the
    limit for an unbounded run; a 10 ms run needs the perturbation to grow by the inverse of the coupling
    error (about 1/0.05) before it counts as unstable, which takes ln(20)/ln(rho) ~ 50-100 steps near
    mid-rise, so the measured limit lies above the crossing: we found 1.3-1.8 times it."""
    ref, sol = reference
    points = {t: (tw.reference_state(ref, sol, t), tw.frozen_growth(ref, sol, t)) for t in (3e-3, 6e-3)}
    predicted, _ = tw.predicted_limit(lambda dt: tw.numerical_radius(ref, sol, points, dt, "jacobi"),
                                      (1e-5, 2e-5, 4e-5, 8e-5), rel=0.1)

    def stable(dt):
        rows, failure, _ = tw.run_core("jacobi", dt)
        return tw.is_stable(rows, failure, ref, sol)
    ok, bad = tw.bisect_limit(stable, 2e-5, 1.6e-4, rel=0.1, log=lambda *_: None)
    measured = math.sqrt(ok * bad)
    assert 1.0 <= measured / predicted <= 2.2, (measured, predicted)
