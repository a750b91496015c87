"""Benchmark table 2: Simo & Vu-Quoc's spin-up against Exudyn (issue 5); see :mod:`scenarios.bench`.

The tip deflection at 5 s, 10 s and at its minimum, against a converged reference: our exact-rotation chain
at N = 4, 8, 16 extrapolated in N (Richardson, with the order measured from the three), cross-checked
against Exudyn's geometrically exact 2-D beam. Only the first 10 s are run (the minimum is at t ≈ 6.8 s).
"""

from __future__ import annotations

import time

import numpy as np

from fsm_core import FsmError

from .bench_common import exudyn_settings, have, quiet_exudyn
from .spinup import SPINUP, run_spinup

__all__ = ["spinup_table", "cheapest", "richardson", "measured_order", "ours_spin", "exudyn_spin"]


SPIN_STOP, SPIN_TIMES = 10.0, (5.0, 10.0)        # [s] first 10 s of the 20 s case: the minimum is at ≈ 6.8 s
SPIN_QUICK_STOP, SPIN_QUICK_TIMES = 1.0, (0.5, 1.0)


def _theta(t: float) -> float:
    """Spin-up angle θ(t) [rad] (:func:`scenarios.spinup.base_angle`), in plain floats: Exudyn calls it
    from C++ hundreds of times per step (its numerical Jacobian), so a BaseState there costs seconds."""
    import math
    if t <= 15.0:
        w = 2 * math.pi / 15
        return 0.4 * (t * t / 2 + (math.cos(w * t) - 1) / (w * w))
    return 6.0 * t - 45.0


def spin_quantities(t: np.ndarray, w: np.ndarray, times) -> np.ndarray:
    """Tip deflection [m] at each of ``times`` and its minimum over the run, shape (len(times) + 1,)."""
    return np.array([np.interp(s, t, w) for s in times] + [np.min(w)])


def ours_spin(n_segments: int, stop: float, times, rtol: float = 1e-6) -> dict:
    """Our exact-rotation planar chain (radau, :func:`scenarios.spinup.run_spinup`)."""
    start = time.perf_counter()
    run = run_spinup(n_segments, "exact", stop=stop, dt=0.1, rtol=rtol)
    if run["failure"]:
        raise FsmError(f"spin-up N = {n_segments}: {run['failure']}")
    return {"q": spin_quantities(run["t"], run["w_tip"], times), "wall": time.perf_counter() - start}


def exudyn_spin(n_elements: int, steps: int, stop: float, times, element: str = "gebeam") -> dict:
    """Exudyn beam of the spin-up data, clamped to a base turned by θ(t), generalized-α (ρ∞ = 0.8).

    ``element``: "gebeam" (ObjectBeamGeometricallyExact2D: shear and rotary inertia, like our chain) or
    "ancf" (ObjectANCFCable2D: Euler–Bernoulli, no rotary inertia). The clamp is three CoordinateConstraints
    on node 0: x = y = 0 and the rotation θ(t) (the slope (cos θ, sin θ) for the ANCF node).
    """
    import exudyn as exu
    from exudyn.itemInterface import (CoordinateConstraint, MarkerNodeCoordinate, NodePoint2DSlope1,
                                      NodePointGround, NodeRigidBody2D, ObjectANCFCable2D,
                                      ObjectBeamGeometricallyExact2D, SensorNode)
    quiet_exudyn()
    s, L = SPINUP, SPINUP.length
    start = time.perf_counter()
    mbs = exu.SystemContainer().AddSystem()
    le = L / n_elements
    if element == "gebeam":
        nodes = [mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[i * le, 0, 0])) for i in range(n_elements + 1)]
        for a, b in zip(nodes, nodes[1:]):
            mbs.AddObject(ObjectBeamGeometricallyExact2D(
                nodeNumbers=[a, b], physicsLength=le, physicsMassPerLength=s.rhoA, physicsCrossSectionInertia=s.rhoI,
                physicsBendingStiffness=s.EI_z, physicsAxialStiffness=s.EA, physicsShearStiffness=s.kGA))
        clamp = {2: lambda mbs, t, i, off: _theta(t)}
    else:
        import math
        nodes = [mbs.AddNode(NodePoint2DSlope1(referenceCoordinates=[i * le, 0, 1, 0])) for i in range(n_elements + 1)]
        for a, b in zip(nodes, nodes[1:]):
            mbs.AddObject(ObjectANCFCable2D(nodeNumbers=[a, b], physicsLength=le, physicsMassPerLength=s.rhoA,
                                            physicsBendingStiffness=s.EI_z, physicsAxialStiffness=s.EA))
        clamp = {2: lambda mbs, t, i, off: math.cos(_theta(t)) - 1.0, 3: lambda mbs, t, i, off: math.sin(_theta(t))}
    ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=mbs.AddNode(NodePointGround()), coordinate=0))
    for c in range(2 + len(clamp)):
        marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=c))
        extra = {"offsetUserFunction": clamp[c]} if c in clamp else {}
        mbs.AddObject(CoordinateConstraint(markerNumbers=[ground, marker], **extra))
    sensor = mbs.AddSensor(SensorNode(nodeNumber=nodes[-1], storeInternal=True,
                                      outputVariableType=exu.OutputVariableType.Position))
    mbs.Assemble()
    settings = exudyn_settings(exu, stop, steps, 0.1)
    settings.timeIntegration.generalizedAlpha.spectralRadius = 0.8
    exu.SolveDynamic(mbs, settings)
    d = mbs.GetSensorStoredData(sensor)
    th = np.array([_theta(t) for t in d[:, 0]])
    w = -np.sin(th) * d[:, 1] + np.cos(th) * d[:, 2]          # tip deflection in the rotating base frame
    return {"q": spin_quantities(d[:, 0], w, times), "wall": time.perf_counter() - start}


def richardson(coarse: np.ndarray, fine: np.ndarray, p) -> np.ndarray:
    """Extrapolation to N → ∞ from N and 2N with order ``p``: fine + (fine − coarse)/(2^p − 1)."""
    return fine + (fine - coarse) / (2.0 ** np.asarray(p) - 1)


def measured_order(q1: np.ndarray, q2: np.ndarray, q4: np.ndarray) -> np.ndarray:
    """Observed order p = log2(|q_N − q_2N| / |q_2N − q_4N|), per quantity."""
    return np.log2(np.abs(q1 - q2) / np.abs(q2 - q4))


def _spin_error(q: np.ndarray, ref: np.ndarray) -> float:
    """Worst relative error of the spin-up quantities against the reference."""
    return float(np.max(np.abs(q - ref) / np.abs(ref)))


def _ours_spin_rows(sizes, stop, times, ref, runs, quick) -> list[dict]:
    """Raw and Richardson (p = 2, the rigid-segment chain's order) rows of our chain at two tolerances."""
    families = {1e-6: runs}
    if not quick:
        families[1e-4] = {n: ours_spin(n, stop, times, rtol=1e-4) for n in sizes}
    rows = []
    for rtol, fam in families.items():
        rows += [{"model": "ours, exact rotations", "N": n, "setting": f"radau rtol {rtol:.0e}",
                  "error": _spin_error(fam[n]["q"], ref), "wall_s": fam[n]["wall"]} for n in sizes]
        for a, b in zip(sizes, sizes[1:]):
            extrap = richardson(fam[a]["q"], fam[b]["q"], 2.0)
            rows.append({"model": "ours + Richardson in N (p = 2)", "N": f"{a}+{b}", "setting": f"radau rtol {rtol:.0e}",
                         "error": _spin_error(extrap, ref), "wall_s": fam[a]["wall"] + fam[b]["wall"]})
    return rows


def spinup_table(quick: bool = False) -> tuple[list[dict], dict]:
    """Rows (model, N, setting, error, wall_s) of table 2 and the reference (values, order, cross-check)."""
    stop, times = (SPIN_QUICK_STOP, SPIN_QUICK_TIMES) if quick else (SPIN_STOP, SPIN_TIMES)
    sizes = (2, 4, 8) if quick else (4, 8, 16)
    runs = {n: ours_spin(n, stop, times) for n in sizes}
    for n, r in runs.items():
        print(f"  spin-up ours N = {n}: {r['wall']:.1f} s")
    q = [runs[n]["q"] for n in sizes]
    p = measured_order(*q)
    ref = richardson(q[1], q[2], p)
    rows = _ours_spin_rows(sizes, stop, times, ref, runs, quick)
    info = {"stop_s": stop, "times_s": list(times), "reference_m": ref.tolist(), "order": p.tolist(),
            "ours_m": {str(n): r["q"].tolist() for n, r in runs.items()}}
    if have("exudyn"):
        rows += _exudyn_spin_rows(stop, times, ref, quick, info)
    else:
        print("  exudyn is not installed (pip install fsm-beam[bench]): spin-up peer skipped")
    print("  MuJoCo hinge chain for the spin-up: not implemented")
    return rows, info


def _exudyn_spin_rows(stop, times, ref, quick, info) -> list[dict]:
    """Exudyn rows on an (element, N, steps per second) grid, and the cross-check of the reference: the
    geometrically exact beam at two N and two steps, extrapolated in dt, then in N (both p = 2)."""
    pair = (2, 4) if quick else (4, 8)
    grid = [("gebeam", n, sps) for n in ((2, 4) if quick else (2, 4, 8)) for sps in (40, 80, 160)]
    grid += [("ancf", 4, 40)] if quick else [("ancf", 4, 40), ("ancf", 4, 80), ("ancf", 8, 80)]
    names = {"gebeam": "Exudyn BeamGeometricallyExact2D", "ancf": "Exudyn ANCFCable2D"}
    rows, got = [], {}
    for element, n, sps in grid:
        try:
            r = exudyn_spin(n, int(sps * stop), stop, times, element)
        except (RuntimeError, ValueError) as err:
            print(f"  Exudyn {element} N = {n} dt = {1 / sps:g} s: failed ({err})")
            continue
        got[element, n, sps] = r
        print(f"  spin-up Exudyn {element} N = {n} dt = {1 / sps:g} s: {r['wall']:.1f} s")
        rows.append({"model": names[element], "N": n, "setting": f"gen.-alpha dt = {1 / sps:g} s",
                     "error": _spin_error(r["q"], ref), "wall_s": r["wall"]})
        info.setdefault("exudyn_m", {})[f"{element}_N{n}_dt{1 / sps:g}"] = r["q"].tolist()
    keys = [("gebeam", n, sps) for n in pair for sps in (80, 160)]
    if all(k in got for k in keys):
        in_dt = [richardson(got[k]["q"], got[k2]["q"], 2.0) for k, k2 in (keys[:2], keys[2:])]
        cross = richardson(*in_dt, 2.0)
        info["exudyn_extrapolated_m"] = cross.tolist()
        info["crosscheck_discrepancy"] = _spin_error(cross, ref)
        rows.append({"model": "Exudyn BeamGeometricallyExact2D + Richardson in dt and N", "N": f"{pair[0]}+{pair[1]}",
                     "setting": "dt = 0.0125 + 0.00625 s", "error": info["crosscheck_discrepancy"],
                     "wall_s": sum(got[k]["wall"] for k in keys)})
        print(f"  cross-check: Exudyn extrapolated against our reference: {info['crosscheck_discrepancy']:.2e}")
    return rows


def cheapest(rows: list[dict], tolerances=(1e-2, 1e-3)) -> list[dict]:
    """Per model family and tolerance, the cheapest row whose error is below it (table 2's summary)."""
    out = []
    for tol in tolerances:
        for family in dict.fromkeys(r["model"].split(" +")[0].split(",")[0] for r in rows):
            ok = [r for r in rows if r["model"].startswith(family) and r["error"] < tol]
            best = min(ok, key=lambda r: r["wall_s"]) if ok else None
            out.append({"tolerance": tol, "family": family, "cheapest": f"{best['model']} N = {best['N']}, "
                        f"{best['setting']}" if best else "not reached", "error": best["error"] if best else
                        float("nan"), "wall_s": best["wall_s"] if best else float("nan")})
    return out
