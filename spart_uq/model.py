"""Layer 1 -- the SPART physics of the paper, as pure NumPy functions.

Every function broadcasts its array arguments and works in SI units; the
equation numbers (1)-(9) are those of the paper [1] (``shared/paper``), the
contract is ``shared/MODEL.md``.  Nothing here integrates, samples or does I/O.

References
----------
[1] "The influence of the twist of an active-reactive type projectile-piercer
    on its penetration depth into the soil" (the SPART paper), Eqs. (1)-(9)
    and Table 1.
"""
from __future__ import annotations

import numpy as np

G_EARTH = 9.81  # [m/s^2], the paper's g

#: The paper's nominal values (MODEL.md, "Symbols"); any input left out of a
#: call to :func:`spart_uq.simulate` takes its value from here.
NOMINAL: dict[str, float] = {
    "D": 0.1524,          # outer diameter [m]
    "beta_deg": 36.0,     # half-angle of the conical head [deg]
    "M0": 533.0,          # initial total mass [kg] (Table 1, row 2)
    "M_ch": 18.0,         # propellant mass [kg] (Table 1, row 2)
    "V_ent": 280.2,       # entry velocity [m/s] (Table 1, row 2)
    "omega0": 350.0,      # spin rate at entry [rad/s]
    "theta_deg": 90.0,    # axis to horizontal, 90 = straight down [deg]
    "F0": 27514.68,       # Poncelet static term [N]
    "B": 11.087,          # Poncelet dynamic term [N s^2/m^2]
    "mu0": 0.2,           # sliding friction steel on soil [-]
    "a": 0.23,            # spin-drag coefficient of (8) [m]
    "b": 0.2,             # spin-drag coefficient of (8) [-] (paper: b = mu0)
    "Delta": 599.32,      # spin-drag coefficient of (8) [m/s]
    "alpha": 0.0,         # strength attenuation rate in (2 - exp(-alpha x)) [1/m]
    "b1": 0.0,            # star-shaped head coefficient of (9) [m]
    "omega1": 0.0,        # star-shaped head angular velocity of (9) [rad/s]
    "I_sp": 2620.0,       # specific impulse [N s/kg]
    "k_rot": 0.03,        # share of thrust spent on the spin [-]
    "R": 50.3e3,          # fixed thrust (constant_thrust mode, climb to V_opt) [N]
}

#: Optional inputs: no nominal value, a computed default.
OPTIONAL = ("I",)  # moment of inertia [kg m^2]; default a * mu * M, Eq. (5)

#: Gas-dynamic inputs of the thrust-loss ratio (7): nominal values.
NOMINAL_GAS: dict[str, float] = {"k_gas": 1.25, "nu": 0.585, "alpha_crit": 0.125}

#: Allowed range of every input: (low, high, low_inclusive, high_inclusive).
BOUNDS: dict[str, tuple[float, float, bool, bool]] = {
    "D": (0.0, np.inf, False, False),
    "beta_deg": (0.0, 90.0, False, False),
    "M0": (0.0, np.inf, False, False),
    "M_ch": (0.0, np.inf, True, False),
    "V_ent": (0.0, np.inf, True, False),
    "omega0": (0.0, np.inf, True, False),
    "theta_deg": (-90.0, 90.0, True, True),
    "F0": (0.0, np.inf, False, False),
    "B": (0.0, np.inf, False, False),
    "mu0": (0.0, np.inf, True, False),
    "a": (0.0, np.inf, True, False),
    "b": (0.0, np.inf, True, False),
    "Delta": (0.0, np.inf, True, False),
    "alpha": (0.0, np.inf, True, False),
    "b1": (0.0, np.inf, True, False),
    "omega1": (0.0, np.inf, True, False),
    "I_sp": (0.0, np.inf, False, False),
    "k_rot": (0.0, 1.0, True, False),
    "R": (0.0, np.inf, True, False),
    "I": (0.0, np.inf, False, False),
    "k_gas": (1.0, np.inf, False, False),
    "nu": (0.0, 1.0, True, False),
    "alpha_crit": (0.0, np.inf, True, False),
}


def friction_arm(mu0, D, beta):
    """Rotational-friction arm mu of the conical head, Eq. (3) [1].

    mu = (pi/4) mu0 D / (2 cos beta); the paper rounds pi/8 to 0.39.

    Parameters
    ----------
    mu0 : array_like -- sliding friction coefficient [-]
    D : array_like -- outer diameter [m]
    beta : array_like -- half-angle of the head cone [rad]

    Returns
    -------
    mu : ndarray -- friction arm [m]
    """
    return np.pi / 4.0 * mu0 * D / (2.0 * np.cos(beta))


def poncelet_drag(V, F0, B):
    """Drag of the non-rotating penetrator, F_V = F0 + B V^2 [N] ([1], Table 1 text).

    V : array_like -- speed [m/s]; F0 [N]; B [N s^2/m^2].
    """
    return F0 + B * V * V


def attenuation(x, alpha):
    """Strength-attenuation factor (2 - exp(-alpha x)) of Eq. (8) [-].

    x : array_like -- depth of the tip [m]; alpha : array_like -- rate [1/m].
    Equals 1 at alpha = 0 (the paper's Table 1 setting).
    """
    return 2.0 - np.exp(-alpha * x)


def spin_factor(V, omega, a, b, Delta, b1=0.0, omega1=0.0):
    """Spin reduction of drag, the last factor of Eqs. (8)-(9) [-].

    (V + Delta) / (V + b1 omega1 + b (V + a omega) + Delta).

    V [m/s]; omega [rad/s]; a [m]; b [-]; Delta [m/s]; b1 [m]; omega1 [rad/s].
    Note: at omega = 0 it is not 1 (MODEL.md, "Known faults").
    """
    return (V + Delta) / (V + b1 * omega1 + b * (V + a * omega) + Delta)


def spin_drag(V, omega, x, F0, B, a, b, Delta, alpha=0.0, b1=0.0, omega1=0.0):
    """Soil drag of a spinning cone (8), or star-shaped head (9) with b1 > 0 [N].

    F = F_V (2 - exp(-alpha x)) (V + Delta) / (V + b1 omega1 + b (V + a omega) + Delta)

    Parameters
    ----------
    V : array_like -- speed [m/s]
    omega : array_like -- spin rate [rad/s]
    x : array_like -- depth [m]
    F0 [N], B [N s^2/m^2], a [m], b [-], Delta [m/s], alpha [1/m], b1 [m],
    omega1 [rad/s] : array_like -- coefficients, see :data:`NOMINAL`.
    """
    return (poncelet_drag(V, F0, B) * attenuation(x, alpha)
            * spin_factor(V, omega, a, b, Delta, b1, omega1))


def braking_moment(F, mu):
    """Friction moment of the rotating head, M_br = mu F, Eq. (3) [N m]."""
    return mu * F


def spin_moment(R, k_rot, D):
    """Spin-keeping moment of the motor, M_ps = k_rot R D / 2, Eq. (4) [N m]."""
    return k_rot * R * D / 2.0


def routh_omega(V, M, I, mu):
    """Spin rate by Routh's hypothesis I omega = mu M V, Eq. (5) [rad/s].

    V [m/s]; M [kg]; I [kg m^2]; mu [m] (:func:`friction_arm`).
    With the default I = a mu M this is V / a.
    """
    return mu * M * V / I


def default_inertia(a, mu, M):
    """Moment of inertia I = a mu M, the paper's first approximation a = I/(mu M) [kg m^2]."""
    return a * mu * M


def translational_acceleration(M, R, F, k_rot, g_sin_theta):
    """dV/dt from Eq. (1): ((1 - k_rot) R + M g sin(theta) - F) / M [m/s^2].

    M [kg]; R thrust [N]; F drag [N]; k_rot [-]; g_sin_theta [m/s^2].
    """
    return ((1.0 - k_rot) * R - F) / M + g_sin_theta


def spin_acceleration(I, F, R, mu, k_rot, D):
    """d omega/dt from Eqs. (2)-(4): (-mu F + k_rot R D/2) / I [rad/s^2]."""
    return (spin_moment(R, k_rot, D) - braking_moment(F, mu)) / I


def thrust_loss_ratio(k_gas=NOMINAL_GAS["k_gas"], nu=NOMINAL_GAS["nu"],
                      alpha_crit=NOMINAL_GAS["alpha_crit"]):
    """Thrust of a non-rotating over a rotating motor, P0/P_rot, Eq. (7) [-].

    P0/P_rot = (1 + k/(k-1) alpha_crit^2)^(1/(1-nu)).

    Parameters
    ----------
    k_gas : array_like -- heat-capacity ratio of the gas, > 1 [-]
    nu : array_like -- burn-rate pressure exponent, 0 <= nu < 1 [-]
    alpha_crit : array_like -- swirl at the nozzle throat, >= 0 [-]

    Returns
    -------
    ratio : ndarray -- >= 1; 1.10-1.47 over the paper's ranges, 1 at alpha_crit = 0.
    """
    k_gas, nu, alpha_crit = (np.asarray(v, dtype=float) for v in (k_gas, nu, alpha_crit))
    _check_range("k_gas", k_gas)
    _check_range("nu", nu)
    _check_range("alpha_crit", alpha_crit)
    return (1.0 + k_gas / (k_gas - 1.0) * alpha_crit ** 2) ** (1.0 / (1.0 - nu))


def v_opt_poncelet(F0, B):
    """Optimal speed sqrt(F0/B) that maximises V/F_V, depth per unit impulse [m/s]."""
    return np.sqrt(F0 / B)


def _check_range(name, value):
    """Raise ValueError naming ``name`` if any element is outside BOUNDS[name]."""
    lo, hi, lo_inc, hi_inc = BOUNDS[name]
    v = np.asarray(value, dtype=float)
    if v.size:  # the common case, all valid, in two reductions (NaN fails both tests)
        v_min, v_max = v.min(), v.max()
        if (v_min > lo or (lo_inc and v_min == lo)) and (v_max < hi or (hi_inc and v_max == hi)) \
                and np.isfinite(v_max) and np.isfinite(v_min):
            return
    bad = ~np.isfinite(v) | (v < lo) | (v > hi)
    if not lo_inc:
        bad |= v == lo
    if not hi_inc:
        bad |= v == hi
    if np.any(bad):
        allowed = f"{'[' if lo_inc else '('}{lo:g}, {hi:g}{']' if hi_inc else ')'}"
        if v.ndim:
            i = int(np.flatnonzero(bad.ravel())[0])
            got = f"row {i} is {float(v.ravel()[i])!r}"
        else:
            got = f"got {float(v)!r}"
        raise ValueError(f"input {name!r} must be finite and in {allowed}; {got}")
