"""The "exact" stepper: modal superposition of a linear beam, each step an exact update.

For the "axial" DOF set on a base that translates without rotating, Kane's equations α ẏ = F − h
(Jin et al. 2000, eq. 23) are exactly linear with constant coefficients::

    M q̈ + C q̇ + K q = f0 − b a_b(t)      (M = α, h = b a_b, F = f0 − K q − C q̇)

The stepper reads M, C, K, f0 and b off the model's own equations (:class:`BeamSystem`, evaluated at
chosen states) and checks that they are linear. ``scipy.linalg.eigh(K, M)`` gives mass-normalised
modes Φ (Φᵀ M Φ = I, Φᵀ K Φ = Ω²); Φᵀ C Φ must be diagonal (2ζ_k ω_k; true for the stiffness-
proportional dampers of :func:`fsm_core.discretise`). Over one :class:`BasePiece` the base
acceleration is constant ("taylor" and "hold": a_b at the piece start; "linear": 0), so each mode is a
damped oscillator under a constant force p_k, stepped exactly:

    e = η − p/ω²,  [e, ė](t + h) = T(h) [e, ė](t),
    T = [[A + σB, B], [−ω²B, A − σB]],  A = e^{−σh} cos ω_d h,  B = e^{−σh} sin(ω_d h)/ω_d,

σ = ζω, ω_d² = ω²(1 − ζ²); continued analytically (cosh, sinh) for ζ > 1 and by series near ζ = 1.
``step_to`` takes one step to the target whatever its length: there is no time-step error, and a
step costs O(n_modes) (T(h) is cached per step size). q and y are formed (O(n n_modes)) only when
read.

Modal truncation: with ``cutoff`` [rad/s], modes with ω > cutoff are not integrated; they follow the
load quasi-statically (η_k = p_k/ω_k², η̇_k = 0: the static correction of the mode-acceleration
method), which keeps the static response exact. A restart projects the new state onto the kept modes;
the dropped modes' dynamic part is lost.

A base that is not a :class:`BasePiece` (a general callable of time) is refused: its acceleration over
a step is unknown, and sampling it would bring back a time-step error.
"""
import numpy as np
import scipy.linalg

from . import state_io as io
from .base import BasePiece, BaseState
from .errors import FsmError, require
from .stepper import Stepper, StepOptions, _real
from .system import BeamSystem

__all__ = ["ModalStepper", "ModalBasis", "modal_basis"]

_LINEAR_TOL = 1e-10   # mismatch of F − h against the linear model, relative to its terms
_DIAG_TOL = 1e-9      # off-diagonal of Φᵀ C Φ, relative to the largest modal damping
_SERIES = 1e-2        # |ω_d² h²| below this: series for cos and sin/x (near-critical damping)
_CACHE = 8            # step sizes whose T(h) is kept


class ModalBasis:
    """Modes of M q̈ + C q̇ + K q = f0 − b a_b and the loads in modal form.

    Attributes
    ----------
    M, C, K : ndarray, shape (n, n)
        Mass [kg], damping [N.s/m] and stiffness [N/m] matrices.
    f0, b : ndarray, shape (n,)
        Constant generalized force [N] at the base angle ``phi``, and the coupling [kg] of the base
        acceleration (h = b a_b).
    omega, zeta : ndarray, shape (n,)
        Natural frequencies [rad/s], ascending, and modal damping ratios.
    phi_modes : ndarray, shape (n, n)
        Mass-normalised mode shapes, one per column.
    evaluations : int
        Evaluations of the equations it took.
    """

    def __init__(self, system, phi):
        self.system, self.evaluations = system, 0
        n = system.n
        zero = np.zeros(n)
        g0 = self._unbalanced(zero, zero, BaseState(phi=phi))
        self.f0, self.b = g0, g0 - self._unbalanced(zero, zero, BaseState(a=1.0, phi=phi))
        # The axial chain's joint springs and dampers act on its own coordinates (F = −K q − C y + loads,
        # h = 0), so K and C are the diagonal joint constants; _check_linear verifies the whole model
        # against them at a random state, which is what probing every column (2n evaluations) would show.
        model = system.model
        self.K, self.C = np.diag(model.compress(model.K_linear)), np.diag(model.compress(model.C))
        self.M = self._alpha(zero, zero, BaseState(phi=phi))
        self.phi = phi
        self._check_linear()
        self._modes()

    def _unbalanced(self, q, y, base):
        self.evaluations += 1
        return BeamSystem(self.system.model, lambda t: base).unbalanced(0.0, q, y)

    def _alpha(self, q, y, base):
        self.evaluations += 1
        return BeamSystem(self.system.model, lambda t: base).evaluate(0.0, q, y).alpha

    def _check_linear(self):
        """F − h and α at a random state and base motion must be those of the linear model."""
        rng = np.random.default_rng(1)
        n = self.f0.size
        q, y = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
        base = BaseState(x=0.3, v=1.7, a=-2.9e3, phi=self.phi)
        terms = (self.K @ q, self.C @ y, self.b * base.a, self.f0)
        predicted = terms[3] - terms[0] - terms[1] - terms[2]
        scale = sum(np.abs(t) for t in terms) + np.finfo(float).tiny
        bad = np.max(np.abs(self._unbalanced(q, y, base) - predicted) / scale)
        alpha = self._alpha(q, y, base)
        bad_alpha = np.max(np.abs(alpha - self.M)) / np.max(np.abs(self.M))
        if max(bad, bad_alpha) > _LINEAR_TOL:
            raise FsmError(f"integrator 'exact': the equations of this model are not linear with constant "
                           f"coefficients (mismatch {max(bad, bad_alpha):.3g}), so a modal solution is not exact")

    def _modes(self):
        if not np.allclose(self.K, self.K.T, rtol=1e-12, atol=0):
            raise FsmError("integrator 'exact': the stiffness matrix is not symmetric")
        lam, Phi = scipy.linalg.eigh(0.5 * (self.K + self.K.T), 0.5 * (self.M + self.M.T))
        require(lam[0] > 0, "lowest eigenvalue ω² of K φ = ω² M φ", float(lam[0]),
                "the 'exact' integrator needs a beam held by the base (every ω > 0)")
        D = Phi.T @ self.C @ Phi
        d = np.diag(D).copy()
        off = np.max(np.abs(D - np.diag(d))) if d.size > 1 else 0.0
        if off > _DIAG_TOL * max(np.max(np.abs(d)), np.finfo(float).tiny):
            raise FsmError(f"integrator 'exact': the damping is not modal (off-diagonal of ΦᵀCΦ = {off:.3g} "
                           f"N.s/m against {np.max(np.abs(d)):.3g}); it needs C proportional within the modes")
        self.omega, self.phi_modes = np.sqrt(lam), Phi
        self.zeta = d / (2 * self.omega)

    def loads(self, phi):
        """(f0, b) at the base angle ``phi`` [rad]: re-evaluated (2 evaluations) when it differs."""
        if phi == self.phi:
            return self.f0, self.b
        n = self.f0.size
        zero = np.zeros(n)
        g0 = self._unbalanced(zero, zero, BaseState(phi=phi))
        return g0, g0 - self._unbalanced(zero, zero, BaseState(a=1.0, phi=phi))


def _require_beam(system):
    if not isinstance(system, BeamSystem):
        raise FsmError(f"integrator 'exact' needs a BeamSystem (its model's equations), not "
                       f"{type(system).__name__}")


def modal_basis(system, phi=0.0):
    """The :class:`ModalBasis` of a linear BeamSystem (see :class:`ModalStepper` for the conditions)."""
    _require_beam(system)
    model = system.model
    if model.dofs != "axial":
        raise FsmError(f"integrator 'exact' is not applicable: dofs = {model.dofs!r}, but only the 'axial' "
                       f"chain is exactly linear (planar and spatial bending are nonlinear in the rotations)")
    if model.contact:
        raise FsmError("integrator 'exact' is not applicable: support = 'contact' is unilateral (the follower "
                       "can leave the cam), so the equations are not linear; use an adaptive integrator")
    return ModalBasis(system, phi)


def transition(omega, zeta, h):
    """T(h) of ë + 2ζω ė + ω² e = 0 as four arrays (T11, T12, T21, T22), shape of omega."""
    sigma = zeta * omega
    s = (omega - sigma) * (omega + sigma)                     # ω_d² (negative: overdamped)
    x = s * h * h
    A, B = np.empty_like(omega), np.empty_like(omega)
    ser = np.abs(x) < _SERIES
    if np.any(ser):
        xs, E = x[ser], np.exp(-sigma[ser] * h)
        A[ser] = E * (1 - xs / 2 * (1 - xs / 12 * (1 - xs / 30 * (1 - xs / 56))))
        B[ser] = E * h * (1 - xs / 6 * (1 - xs / 20 * (1 - xs / 42 * (1 - xs / 72))))
    und = ~ser & (s > 0)
    if np.any(und):
        wd, E = np.sqrt(s[und]), np.exp(-sigma[und] * h)
        A[und], B[und] = E * np.cos(wd * h), E * np.sin(wd * h) / wd
    ovr = ~ser & (s < 0)
    if np.any(ovr):
        mu, sg, w = np.sqrt(-s[ovr]), sigma[ovr], omega[ovr]
        e1 = np.exp(-w * w / (sg + mu) * h)                   # e^{−(σ−μ)h}, σ − μ = ω²/(σ+μ)
        diff = -e1 * np.expm1(-2 * mu * h)                    # e^{−(σ−μ)h} − e^{−(σ+μ)h}
        A[ovr], B[ovr] = e1 - 0.5 * diff, diff / (2 * mu)
    return A + sigma * B, B, -omega * omega * B, A - sigma * B


class ModalStepper(Stepper):
    """Exact modal integration of a linear beam (module docstring): method "exact".

    Preconditions, checked when built and at every :meth:`refresh` and :meth:`restart`: the system is
    a :class:`BeamSystem` of a model with ``dofs == "axial"`` whose equations are linear; the base is
    a :class:`BasePiece` (as :class:`~fsm_core.simulation.Simulation` makes from a BaseState,
    ``set_input`` or a SampledBase) that does not rotate (ω_b = α_b = 0). Otherwise FsmError.

    Parameters
    ----------
    cutoff : float or None
        Highest natural frequency [rad/s] integrated; the modes above it follow quasi-statically.
        None keeps every mode.

    ``options`` are not used (there are no tolerances); ``nfev`` counts the evaluations of the
    equations made to build the modes (2n + 5) and for a new base angle (2), none per step.
    """

    _state = ("_t", "_eta", "_deta", "_p")

    def __init__(self, system, t0, q0, y0, options=StepOptions(), method="exact", cutoff=None):
        require(cutoff is None or _real(cutoff) and cutoff > 0, "cutoff", cutoff,
                "it must be None (every mode) or a frequency > 0 rad/s")
        _require_beam(system)
        piece = self._piece(system)
        basis = modal_basis(system, piece.start.phi)
        self.basis, self.cutoff = basis, None if cutoff is None else float(cutoff)
        keep = np.ones(system.n, bool) if cutoff is None else basis.omega <= cutoff
        self._keep = keep
        self._Phi, self._w, self._z = basis.phi_modes[:, keep], basis.omega[keep], basis.zeta[keep]
        self._Phi_static = basis.phi_modes[:, ~keep] / basis.omega[~keep] ** 2
        self._PhiT_M = basis.phi_modes.T @ basis.M              # η = Φᵀ M q
        self._cache, built = {}, basis.evaluations
        super().__init__(system, t0, q0, y0, options, method)
        self._sys.nfev += built

    n_modes = property(lambda self: int(self._w.size), doc="Modes integrated (those below the cutoff).")

    @staticmethod
    def _piece(system):
        piece = getattr(system, "base", None)
        if not isinstance(piece, BasePiece):
            raise FsmError(f"integrator 'exact' needs the base as a BasePiece (a BaseState, set_input or a "
                           f"SampledBase), not {type(piece).__name__}: the base acceleration over a step "
                           f"must be known in closed form")
        s = piece.start
        if s.omega != 0 or s.alpha != 0:
            raise FsmError(f"integrator 'exact' is not applicable: base rotation omega_base = {s.omega!r} "
                           f"rad/s, alpha_base = {s.alpha!r} rad/s2; it needs a base that does not rotate")
        return piece

    def _forcing(self):
        """Modal force p = Φᵀ(f0 − b a_b) of the current base piece, shape (n,)."""
        piece = self._piece(self._sys.system)
        a = 0.0 if piece.rule == "linear" else piece.start.a
        before = self.basis.evaluations
        f0, b = self.basis.loads(piece.start.phi)
        self._sys.nfev += self.basis.evaluations - before
        return self.basis.phi_modes.T @ (f0 - b * a)

    def _start(self, t, q, y):
        p = self._forcing()
        self._t, self._p = t, p
        self._eta, self._deta = (self._PhiT_M @ q)[self._keep], (self._PhiT_M @ y)[self._keep]

    def refresh(self):
        """The base piece changed at t with the state continuous: take its load."""
        self._p = self._forcing()

    def _time(self):
        return self._t

    def _qy(self):
        q = self._Phi @ self._eta + self._Phi_static @ self._p[~self._keep]
        return q, self._Phi @ self._deta

    def _ydot(self):
        w = self._w
        return self._Phi @ (self._p[self._keep] - 2 * self._z * w * self._deta - w * w * self._eta)

    def _coefficients(self, h):
        T = self._cache.get(h)
        if T is None:
            if len(self._cache) >= _CACHE:
                self._cache.pop(next(iter(self._cache)))
            T = self._cache[h] = transition(self._w, self._z, h)
        return T

    def _advance(self, t_target):
        T11, T12, T21, T22 = self._coefficients(t_target - self._t)
        eta_p = self._p[self._keep] / (self._w * self._w)
        e, de = self._eta - eta_p, self._deta
        self._eta, self._deta = eta_p + (T11 * e + T12 * de), T21 * e + T22 * de
        self._t = t_target

    def _state_body(self):
        """t [s], modal coordinates η and rates η̇ of the kept modes, the modal force p and the cutoff."""
        return {"t": io.encode(self._t), "eta": io.encode(self._eta), "deta": io.encode(self._deta),
                "p": io.encode(self._p), "cutoff": io.encode(self.cutoff)}

    def _load_body(self, body):
        w, m = "stepper state.body", self._w.size
        body = io.fields(body, ("t", "eta", "deta", "p", "cutoff"), w)
        cutoff = io.decode(body["cutoff"], f"{w}.cutoff")
        if cutoff != self.cutoff:
            raise FsmError(f"{w}: cutoff = {cutoff!r} in the state, but {self.cutoff!r} in this stepper")
        self._t = io.real(body["t"], f"{w}.t")
        self._eta, self._deta = (io.array(body[k], f"{w}.{k}", (m,)) for k in ("eta", "deta"))
        self._p = io.array(body["p"], f"{w}.p", (self._sys.n,))
