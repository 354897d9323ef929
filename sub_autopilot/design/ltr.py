"""LQG/LTR design of the model-based compensator (Milliken 1984, chapter 4).

The recipe, with the thesis's equation numbers:

1. Augment the plant with a first-order lag on each input (section 4.4): the
   12-state "plant" ``(A, B, C)`` whose inputs are the lag inputs
   (sternplane, rudder) and whose last two states are the lag outputs, i.e.
   the surface deflections.  The fairwater column is removed.
2. Loop shape with ``L = sqrt(mu) C'`` (eq. 4.50/4.53) and solve the filter
   algebraic Riccati equation (eq. 4.33, written in its standard filter form
   ``A F + F A' + L L' - F C' theta^-1 C F = 0``) for the filter gain
   ``H = F C' theta^-1`` (eq. 4.34).
3. Recover the loop with the control Riccati equation (eq. 4.38) with
   ``Q = q C'C`` (eq. 4.39): ``G = R^-1 B' P`` (eq. 4.40).

The compensator is then (eqs. 4.4-4.5)::

    z' = (A - B G - H C) z - H e,   u = -G z,   e = r - y.

Units are the thesis's: states ft, ft/s, rad, rad/s; inputs rad; outputs
``psi`` in rad and ``z`` in ft.  Radians for psi is the convention that
reproduces the thesis's gains (``G[1, 8] = -sqrt(q)``) and margins; designing
with psi in degrees gives a different compensator (see ``docs/design.md``).

Integral action (beyond the thesis).  With ``integrator_rad_s = wi > 0`` the
design model is the plant with a PI corner ``(1 + wi/s)`` on each output,
``y_d = (1 + wi/s) y``: two states ``xi' = wi y`` are inserted after the ten
plant states (the lag states stay last), ``C_d = [C_p, I, 0]``, and the whole
recipe (loop shape ``L = sqrt(mu) C_d'`` of the model written with the unscaled
integrator ``xi' = y``, ``y_d = y + wi xi`` -- rows ``wi^2 sqrt(mu)`` on the scaled
integrator states; recovery ``Q = q C_d'C_d``) runs on this 14-state model.  Because ``L`` has rows on the integrator states they are
driven by the filter's noise, so the filter stabilizes them (an integrator
appended at the plant INPUT with ``L = sqrt(mu) C'`` would leave them
undetectable, poles at 0).  The compensator that is flown is
``K(s) = K_LQG(s) (1 + wi/s)``: the controller integrates the error itself
(:meth:`Design.compensator`, :class:`sub_autopilot.mbc.DiscreteMBC`).  Since
``(1 + wi/s) I`` is scalar it commutes with the plant, so the loop broken at the
plant output, ``G(s) K(s)``, is exactly the design model's loop and its margins
are those of the 14-state design.

The Riccati equations are solved by :func:`control.lqe` and
:func:`control.lqr`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # python-control is imported where it is used: loading a schedule needs only Design
    import control as ct

__all__ = [
    "INPUT_COLUMNS",
    "AUG_STATES",
    "INT_STATES",
    "Design",
    "augment",
    "augment_integrators",
    "design_ltr",
    "design_from_matrices",
    "compensator",
    "integral_compensator",
    "DEFAULT_Q_BY_SPEED",
]

#: Columns of the 10x3 model input matrix kept by the augmentation (sternplane, rudder).
INPUT_COLUMNS = (0, 2)
#: State names of the augmented model (Table 2.1 then the two lag outputs).
AUG_STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "z", "sternplane", "rudder")
#: State names of the integrator-augmented design model (integral action): the lag states stay last.
INT_STATES = AUG_STATES[:10] + ("xi_psi", "xi_z") + AUG_STATES[10:]
#: The thesis's recovery parameter q at its three design speeds (sections 4.6, 5.3, 5.4).
DEFAULT_Q_BY_SPEED = {20.0: 100.0, 10.0: 300.0, 5.0: 100.0}


@dataclass
class Design:
    """One LQG/LTR compensator design at one speed.

    Attributes
    ----------
    speed_kt : float
        Design speed, knots.
    A : (12, 12) ndarray
        Augmented state matrix (plant plus input lags), thesis units.
    B : (12, 2) ndarray
        Augmented input matrix; inputs are the lag inputs (sternplane, rudder), rad.
    C : (2, 12) ndarray
        Output matrix; outputs psi (rad) and z (ft).
    G : (2, 12) ndarray
        Control gain of eq. 4.40 (rad of lag input per unit of state).
    H : (12, 2) ndarray
        Filter gain of eq. 4.34.
    params : dict
        ``mu``, ``q``, ``theta`` (2x2 list), ``R`` (2x2 list), ``lag_rad_s``.
    margins : dict
        ``additive_gm_db`` [lo, hi], ``additive_pm_deg``, ``multiplicative_gm_db`` [lo, hi],
        ``multiplicative_pm_deg`` and the minima ``alpha``, ``beta`` with their frequencies
        (see :func:`sub_autopilot.design.analysis.mimo_margins`).
    source : str
        Provenance of the linear model the design was made from.
    trim : dict
        ``x0`` (10,) trim state and ``u0`` (3,) trim deflections of the model, rad.
    extra : dict
        Free-form analysis results stored with the record (poles, zeros, crossovers).
    feedforward : dict
        Turn feedforward table (:func:`sub_autopilot.design.feedforward.steady_turn_table`);
        empty for designs without one (the thesis's).
    """

    speed_kt: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    G: np.ndarray
    H: np.ndarray
    params: dict
    margins: dict = field(default_factory=dict)
    source: str = ""
    trim: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    feedforward: dict = field(default_factory=dict)

    def __post_init__(self):
        self.A = np.asarray(self.A, dtype=float)
        self.B = np.asarray(self.B, dtype=float)
        self.C = np.asarray(self.C, dtype=float)
        self.G = np.asarray(self.G, dtype=float)
        self.H = np.asarray(self.H, dtype=float)
        n = self.A.shape[0]
        shapes = {
            "A": (self.A.shape, (n, n)),
            "B": (self.B.shape, (n, 2)),
            "C": (self.C.shape, (2, n)),
            "G": (self.G.shape, (2, n)),
            "H": (self.H.shape, (n, 2)),
        }
        for name, (seen, want) in shapes.items():
            if seen != want:
                raise ValueError(f"Design.{name} must be {want}, got {seen}")

    @property
    def n_states(self) -> int:
        """Number of estimator states (12 for the thesis's augmentation, 14 with integral action)."""
        return self.A.shape[0]

    @property
    def integrator_rad_s(self) -> float:
        """PI corner ``wi`` of the integral action, rad/s; 0 for the thesis's designs."""
        return float(self.params.get("integrator_rad_s", 0.0) or 0.0)

    def compensator(self) -> ct.StateSpace:
        """The compensator flown, from error e (psi rad, z ft) to lag input u (rad).

        ``K_LQG(s)`` of eq. 4.6 for the thesis's designs; ``K_LQG(s) (1 + wi/s)`` with
        integral action (:func:`integral_compensator`).
        """
        if self.integrator_rad_s > 0.0:
            return integral_compensator(self.A, self.B, self.C, self.G, self.H, self.integrator_rad_s)
        return compensator(self.A, self.B, self.C, self.G, self.H)

    def plant(self) -> ct.StateSpace:
        """The augmented plant ``G(s) = C (sI - A)^-1 B`` of eq. 4.23."""
        import control as ct  # noqa: PLC0415

        return ct.ss(self.A, self.B, self.C, np.zeros((2, 2)))


def augment(model, lag_rad_s: float = 0.1):
    """Augment a 10-state model with the input lags of section 4.4.

    Parameters
    ----------
    model : sub_sim.linear_model.LinearModel
        Model with A (10x10), B (10x3, columns sternplane, fairwater, rudder), C (2x10).
    lag_rad_s : float
        Break frequency of the lag ``a / (s + a)`` on each input, rad/s (thesis: 0.1).

    Returns
    -------
    A : (12, 12) ndarray
        ``[[A_p, B_p C_a], [0, A_a]]`` with ``A_a = -a I``, ``C_a = I``.
    B : (12, 2) ndarray
        ``[[0], [B_a]]`` with ``B_a = a I``.
    C : (2, 12) ndarray
        ``[C_p, 0]``.
    """
    a = float(lag_rad_s)
    if not np.isfinite(a) or a <= 0.0:
        raise ValueError(f"lag_rad_s must be a positive finite break frequency, got {lag_rad_s!r}")
    Ap = np.asarray(model.A, dtype=float)
    Bp = np.asarray(model.B, dtype=float)[:, list(INPUT_COLUMNS)]
    Cp = np.asarray(model.C, dtype=float)
    n = Ap.shape[0]
    A = np.zeros((n + 2, n + 2))
    A[:n, :n] = Ap
    A[:n, n:] = Bp
    A[n:, n:] = -a * np.eye(2)
    B = np.zeros((n + 2, 2))
    B[n:, :] = a * np.eye(2)
    C = np.zeros((2, n + 2))
    C[:, :n] = Cp
    return A, B, C


def augment_integrators(A, B, C, integrator_rad_s: float):
    """Insert the integral action's two states after the ten plant states (see the module docstring).

    Parameters
    ----------
    A, B, C : ndarray
        The 12-state augmented plant of :func:`augment` (plant states, then the two lags).
    integrator_rad_s : float
        PI corner ``wi`` > 0, rad/s: ``xi' = wi y`` and ``y_d = y + xi``.

    Returns
    -------
    A_d (14, 14), B_d (14, 2), C_d (2, 14) : ndarray
        States :data:`INT_STATES`; ``C_d = [C_p, I, 0]`` does not depend on speed or ``wi``.
    """
    wi = float(integrator_rad_s)
    if not np.isfinite(wi) or wi <= 0.0:
        raise ValueError(f"integrator_rad_s must be a positive finite corner frequency, got {integrator_rad_s!r}")
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    n = A.shape[0]
    keep = list(range(n - 2)) + [n, n + 1]  # old states in the new numbering
    Ad = np.zeros((n + 2, n + 2))
    Ad[np.ix_(keep, keep)] = A
    Ad[n - 2 : n, keep] = wi * C
    Bd = np.zeros((n + 2, 2))
    Bd[keep, :] = B
    Cd = np.zeros((2, n + 2))
    Cd[:, keep] = C
    Cd[:, n - 2 : n] = np.eye(2)
    return Ad, Bd, Cd


def _square(name, value, default):
    if value is None:
        return np.array(default, dtype=float)
    m = np.atleast_2d(np.asarray(value, dtype=float))
    if m.shape == (1, 1):
        m = m[0, 0] * np.eye(2)
    if m.shape != (2, 2) or not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be a finite 2x2 matrix or scalar, got {value!r}")
    if not np.allclose(m, m.T) or np.min(np.linalg.eigvalsh(0.5 * (m + m.T))) <= 0.0:
        raise ValueError(f"{name} must be symmetric positive definite, got {m.tolist()}")
    return m


def design_from_matrices(
    A,
    B,
    C,
    speed_kt,
    mu=0.01,
    q=100.0,
    theta=None,
    R=None,
    lag_rad_s=0.1,
    source="",
    trim=None,
    with_margins=True,
    integrator_rad_s=None,
) -> Design:
    """LQG/LTR design from already augmented matrices (see :func:`design_ltr`).

    Parameters
    ----------
    A, B, C : ndarray
        Augmented plant (n x n, n x 2, 2 x n); with ``integrator_rad_s`` the 12-state plant of
        :func:`augment`, which is then augmented by :func:`augment_integrators`.
    speed_kt : float
        Design speed, knots (stored only).
    mu, q, theta, R, lag_rad_s
        As in :func:`design_ltr`; ``lag_rad_s`` is stored only.
    source : str
        Provenance text stored in the design.
    trim : dict, optional
        ``x0``, ``u0`` of the model (stored only).
    with_margins : bool
        Compute the MIMO margins (a frequency sweep, about 0.1 s).
    integrator_rad_s : float or None
        PI corner of the integral action, rad/s (None or 0: the thesis's design, no integral action).
    """
    import control as ct  # noqa: PLC0415

    mu = float(mu)
    q = float(q)
    if not np.isfinite(mu) or mu <= 0.0:
        raise ValueError(f"mu must be positive and finite, got {mu!r}")
    if not np.isfinite(q) or q <= 0.0:
        raise ValueError(f"q must be positive and finite, got {q!r}")
    theta_m = _square("theta", theta, np.eye(2))
    R_m = _square("R", R, np.eye(2))
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    wi = float(integrator_rad_s or 0.0)
    if wi:
        A, B, C = augment_integrators(A, B, C, wi)
    # Loop shape L = sqrt(mu) C' (eq. 4.53); FARE 4.33 with process noise L L' and sensor noise theta.
    L = np.sqrt(mu) * C.T
    if wi:
        # L = sqrt(mu) C_d' of the design model written with the unscaled integrator (xi' = y,
        # y_d = y + wi xi); in the scaled states used here (xi_s = wi xi) its rows are wi^2.
        n = A.shape[0]
        L[n - 4 : n - 2, :] *= wi * wi
    H, _F, _ = ct.lqe(A, L, C, np.eye(L.shape[1]), theta_m)
    # CARE 4.38 with Q = q C'C (eq. 4.39).
    G, _P, _ = ct.lqr(A, B, q * C.T @ C, R_m)
    params = {"mu": mu, "q": q, "theta": theta_m.tolist(), "R": R_m.tolist(), "lag_rad_s": float(lag_rad_s)}
    if wi:
        params["integrator_rad_s"] = wi
    design = Design(
        speed_kt=float(speed_kt),
        A=A,
        B=B,
        C=C,
        G=np.asarray(G),
        H=np.asarray(H),
        params=params,
        source=source,
        trim=dict(trim or {}),
    )
    if with_margins:
        from .analysis import mimo_margins  # local import: analysis imports this module

        design.margins = mimo_margins(design.A, design.B, design.C, design.G, design.H)
    return design


def design_ltr(model, mu=0.01, q=100.0, theta=None, R=None, lag_rad_s=0.1, integrator_rad_s=None) -> Design:
    """Design the LQG/LTR compensator of chapter 4 for a 10-state linear model.

    Parameters
    ----------
    model : sub_sim.linear_model.LinearModel
        Linear model in thesis units (psi in rad, z in ft).
    mu : float
        Loop-shaping scalar, ``L = sqrt(mu) C'`` (thesis: 0.01, so ``L = 0.1 C'``).
    q : float
        Recovery weight, ``Q = q C'C`` (thesis: 100 at 20 and 5 kt, 300 at 10 kt).
    theta : (2, 2) array_like or float, optional
        Sensor-noise intensity of the filter Riccati equation (default identity).
    R : (2, 2) array_like or float, optional
        Control weight of the control Riccati equation (default identity).
    lag_rad_s : float
        Input lag break frequency, rad/s (default 0.1).
    integrator_rad_s : float or None
        PI corner of the integral action, rad/s (default None: the thesis's design).

    Returns
    -------
    Design
        Augmented matrices, gains, parameters and MIMO margins.
    """
    A, B, C = augment(model, lag_rad_s)
    trim = {"x0": np.asarray(model.x0, float).tolist(), "u0": np.asarray(model.u0, float).tolist()}
    return design_from_matrices(
        A,
        B,
        C,
        model.speed_kt,
        mu=mu,
        q=q,
        theta=theta,
        R=R,
        lag_rad_s=lag_rad_s,
        source=getattr(model, "source", ""),
        trim=trim,
        integrator_rad_s=integrator_rad_s,
    )


def compensator(A, B, C, G, H) -> ct.StateSpace:
    """State-space ``K_LQG(s) = G (sI - A + BG + HC)^-1 H`` (eq. 4.6), input e = r - y, output u.

    The realization is ``z' = (A - BG - HC) z + H e``, ``u = G z``: the state is
    the negative of the thesis's ``z`` of eq. 4.4, which leaves the transfer
    matrix unchanged.
    """
    import control as ct  # noqa: PLC0415

    A = np.asarray(A, float)
    B = np.asarray(B, float)
    C = np.asarray(C, float)
    G = np.asarray(G, float)
    H = np.asarray(H, float)
    return ct.ss(A - B @ G - H @ C, H, G, np.zeros((G.shape[0], H.shape[1])))


def integral_compensator(A, B, C, G, H, integrator_rad_s) -> ct.StateSpace:
    """``K_LQG(s) (1 + wi/s)``: the 14-state design's compensator behind the error integrator.

    States: the ``n`` estimator states (sign as in :func:`compensator`), then ``xi`` (2) with
    ``xi' = wi e``; the estimator is driven by ``e + xi``.
    """
    import control as ct  # noqa: PLC0415

    K = compensator(A, B, C, G, H)
    wi = float(integrator_rad_s)
    n = K.nstates
    AK = np.zeros((n + 2, n + 2))
    AK[:n, :n] = K.A
    AK[:n, n:] = K.B
    BK = np.vstack([K.B, wi * np.eye(2)])
    CK = np.hstack([K.C, np.zeros((2, 2))])
    return ct.ss(AK, BK, CK, np.zeros((2, 2)))
