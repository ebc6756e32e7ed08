"""Passive poppet check valve (thesis eq 3.11-3.19, after Johnston), shared component.

One valve model serves the piezo pump of Chapter 3 (inlet and outlet valves) and the
refeeding circuit of the nonlinear EHA (Section 4.4.1, two check valves). The physics is
written once, as numba functions on a packed constant vector, so any compiled kernel can
call it; :class:`PoppetValve` is the Python-side wrapper.

State of one valve: ``(x, v, q0)`` -- lift x [m] (positive open, slightly negative when
pressed into the seat), lift velocity v [m/s], effective orifice flow q0 [m^3/s]
(positive from the upstream to the downstream port).

Calling from another numba kernel (exact signatures)
----------------------------------------------------
::

    from plants.poppet import (poppet_constants, poppet_derivatives, poppet_flow,
                               poppet_flow_seated, poppet_orifice_area, ideal_valve_flow,
                               poppet_q0_implicit, poppet_relaxation_rate)

    c = poppet_constants(params, density)          # Python side, once: float64 (N_CONST,)
    # inside @njit code, all arguments float64 scalars except c:
    a = poppet_orifice_area(x, c)                  # [m^2], eq 3.13, >= leakage area
    dx, dv, dq0 = poppet_derivatives(x, v, q0, p_up, p_down, c)   # eq 3.12-3.18
    q = poppet_flow(v, q0, c)                      # [m^3/s] net flow up -> down, eq 3.11
    q = poppet_flow_seated(x, v, q0, c)            # same, displacement term only off the seat
    q = ideal_valve_flow(p_up, p_down, c)          # instantaneous orifice valve (Fig 3.5)
    r = poppet_relaxation_rate(x, q0, c)           # [1/s] |d(dq0/dt)/dq0|, for step control
    q0n = poppet_q0_implicit(q0, x, p_up, p_down, h, c)  # backward-Euler q0 update

``p_up`` is the pressure on the side the valve opens away from (the inlet of the check
valve), ``p_down`` the other side, both absolute [Pa]. The upstream volume loses and
the downstream volume gains ``poppet_flow(v, q0, c)``.

Modelling choices (documented, not tuning)
------------------------------------------
* eq 3.14 is printed with ``(Q0 / (C_D a))**2``, which would *accelerate* a reversed
  flow under a reversed pressure difference. The loss must oppose the flow, so the
  quadratic term is written ``Q0 |Q0|``: ``dQ0/dt = a/(rho l) (dp - rho/2 Q0|Q0|/(C_D a)^2)``.
* Orifice area eq 3.13 is evaluated with the lift clipped to ``[0, x_St]`` (end-stop
  penetration is a contact artefact, not extra opening) and floored at the seal-leakage
  area ``a_min = min_area_fraction * A_Va`` (Section 3.2.3, "a minimum positive orifice
  cross sectional area is specified to represent seal leakage").
* Stiffness of the orifice inertia: linearising eq 3.14 gives the relaxation rate
  ``|Q0| / (l C_D^2 a)``. At the quasi-steady flow ``Q0 = C_D a sqrt(2 dp / rho)`` this is
  ``sqrt(2 dp / rho) / l`` (the jet velocity over the orifice length, ~1.5e5 1/s at 90 bar
  and l = 1 mm), independent of a. But when a valve slams shut, a falls by the ratio
  ``A(x_St)/a_min`` (~3000 for Table 3.1) faster than Q0 can follow and the rate becomes
  of order 1e10 1/s for a few nanoseconds. The equation is kept as printed (the physics: the
  quadratic loss of the vanishing orifice kills the trapped flow); integrators must
  either be error-controlled (the piezo pump kernel is) or update q0 with
  :func:`poppet_q0_implicit`, the closed-form backward-Euler step of eq 3.14 for frozen
  a and dp, which is L-stable. :func:`poppet_relaxation_rate` gives the rate for step
  control.
* Seat penetration. Eq 3.16 lets the lift go "slightly negative" against the end-stop
  stiffness k_St. With Table 3.1's k_St = 1000 kN/m and C_F = 0.4, a 90 bar closing
  pressure pushes the 10 mm poppet 0.27 mm into its seat (a 20 mm poppet 1.1 mm), and the
  displacement term A_Va u of eq 3.11 then makes a *shut* valve act as a piston whose
  volumetric compliance A_Va^2 C_F / (k_Sp + k_St) rivals the chamber fluid's. Simulation
  (``experiments.piezo_pump``) shows this reverses the thesis's Figure 3.12 trend for
  large valves and explains most of the Figure 3.5 gap, so it is not what the thesis
  computed. :func:`poppet_flow_seated` applies the displacement term only off the seat
  and is the one the piezo pump uses; :func:`poppet_flow` is eq 3.11 literally.
* The ideal "pressure-difference" valve (Figure 3.5) is the orifice equation with the
  full-lift area for dp > 0 and the leakage area otherwise. Its sqrt has an infinite
  slope at dp = 0; below ``IDEAL_TRANSITION_PA`` (0.1 bar) the flow is linear in dp with
  the same value at the transition (a laminar-transition regularisation; lowering it to
  100 Pa changes the Table 3.1 pump's mean flow by less than 0.01 % at 200-800 Hz).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from acsr.params import PoppetValveParams, check_value

__all__ = [
    "PoppetValve",
    "poppet_constants",
    "poppet_orifice_area",
    "poppet_derivatives",
    "poppet_flow",
    "poppet_flow_seated",
    "poppet_relaxation_rate",
    "poppet_q0_implicit",
    "ideal_valve_flow",
    "N_CONST",
    "IDEAL_TRANSITION_PA",
]

# Indices into the packed constant vector returned by poppet_constants.
I_AREA = 0         #: valve face / seat area A_Va [m^2]
I_DIAMETER = 1     #: seat diameter D_Va [m]
I_LIFT = 2         #: end-stop lift x_St [m]
I_K_SPRING = 3     #: spring stiffness k_Sp [N/m]
I_MASS = 4         #: moving mass m_Va [kg]
I_C_FREE = 5       #: free damping c_Fr [N s/m] (eq 3.19)
I_C_STOP = 6       #: end-stop damping c_St [N s/m] (eq 3.19)
I_K_STOP = 7       #: end-stop stiffness k_St [N/m]
I_PRELOAD = 8      #: spring preload F_Pr [N]
I_CD = 9           #: discharge coefficient C_D [-]
I_CF = 10          #: pressure force coefficient C_F [-]
I_SINCOS = 11      #: sin(theta) cos(theta) [-]
I_INVCOS = 12      #: 1 / cos(theta) [-]
I_LENGTH = 13      #: orifice fluid length l [m]
I_DENSITY = 14     #: fluid density rho [kg/m^3]
I_AREA_MIN = 15    #: seal-leakage area a_min [m^2]
I_AREA_MAX = 16    #: orifice area at full lift a(x_St) [m^2]
I_DP_TR = 17       #: ideal-valve laminar transition pressure [Pa]
N_CONST = 18

#: Laminar transition of the ideal valve's orifice equation [Pa].
IDEAL_TRANSITION_PA = 1e4


def _geometric_area(x: float, diameter: float, sincos: float, invcos: float) -> float:
    # eq 3.13: a = 1/cos(th) * pi/4 * (D^2 - (D - 2 sin(th) cos(th) x)^2)
    inner = diameter - 2.0 * sincos * x
    return invcos * math.pi / 4.0 * (diameter * diameter - inner * inner)


def poppet_constants(params: PoppetValveParams, density: float = 850.0,
                     transition_pressure: float = IDEAL_TRANSITION_PA) -> np.ndarray:
    """Pack a valve's constants for the compiled functions.

    Parameters
    ----------
    params : PoppetValveParams
        The valve (Table 3.1 or Table 4.2).
    density : float
        Fluid density rho [kg/m^3] (not a valve property; Table 3.1: 850).
    transition_pressure : float
        Laminar transition pressure of the ideal valve [Pa].

    Returns
    -------
    np.ndarray
        float64, shape (N_CONST,); indices are the module constants ``I_*``.
    """
    if not isinstance(params, PoppetValveParams):
        raise ValueError(f"params must be a PoppetValveParams, got {type(params).__name__}")
    density = check_value("density", density, "kg/m^3")
    transition_pressure = check_value("transition_pressure", transition_pressure, "Pa")
    sincos = math.sin(params.half_angle) * math.cos(params.half_angle)
    invcos = 1.0 / math.cos(params.half_angle)
    if 2.0 * sincos * params.max_lift >= params.seat_diameter:
        raise ValueError(
            f"PoppetValveParams.max_lift = {params.max_lift} m exceeds the lift at which the "
            f"cone area of eq 3.13 peaks (D_Va / (2 sin cos theta) = "
            f"{params.seat_diameter / (2 * sincos)} m)")
    c = np.zeros(N_CONST)
    c[I_AREA] = params.seat_area
    c[I_DIAMETER] = params.seat_diameter
    c[I_LIFT] = params.max_lift
    c[I_K_SPRING] = params.spring_stiffness
    c[I_MASS] = params.mass
    c[I_C_FREE] = params.free_damping          # eq 3.19
    c[I_C_STOP] = params.endstop_damping       # eq 3.19
    c[I_K_STOP] = params.endstop_stiffness
    c[I_PRELOAD] = params.preload
    c[I_CD] = params.discharge_coefficient
    c[I_CF] = params.force_coefficient
    c[I_SINCOS] = sincos
    c[I_INVCOS] = invcos
    c[I_LENGTH] = params.orifice_length
    c[I_DENSITY] = density
    c[I_AREA_MIN] = params.min_area_fraction * params.seat_area
    c[I_AREA_MAX] = max(_geometric_area(params.max_lift, params.seat_diameter, sincos, invcos),
                        c[I_AREA_MIN])
    c[I_DP_TR] = transition_pressure
    return c


@njit(cache=True)
def poppet_orifice_area(x, c):
    """Conic orifice area a(x) of eq 3.13 [m^2], lift clipped to [0, x_St], >= a_min."""
    xc = min(max(x, 0.0), c[I_LIFT])
    inner = c[I_DIAMETER] - 2.0 * c[I_SINCOS] * xc
    a = c[I_INVCOS] * math.pi / 4.0 * (c[I_DIAMETER] * c[I_DIAMETER] - inner * inner)  # eq 3.13
    return max(a, c[I_AREA_MIN])


@njit(cache=True)
def poppet_derivatives(x, v, q0, p_up, p_down, c):
    """Time derivatives ``(dx/dt, dv/dt, dq0/dt)`` of one poppet valve.

    Parameters: lift x [m], velocity v [m/s], orifice flow q0 [m^3/s], port pressures
    p_up, p_down [Pa], packed constants c. Units of the result: m/s, m/s^2, m^3/s^2.
    """
    dp = p_up - p_down
    a = poppet_orifice_area(x, c)
    cda = c[I_CD] * a
    rho = c[I_DENSITY]
    # eq 3.14 with the loss opposing the flow (Q0|Q0|, see module docstring)
    dq0 = a / (rho * c[I_LENGTH]) * (dp - 0.5 * rho * q0 * abs(q0) / (cda * cda))
    f = c[I_AREA] * c[I_CF] * dp - c[I_K_SPRING] * x - c[I_PRELOAD]
    if x < 0.0:            # case 1, poppet shut (pressed into the seat), eq 3.16
        f -= c[I_C_STOP] * v + c[I_K_STOP] * x
    elif x <= c[I_LIFT]:   # case 2, partially open, eq 3.17
        f -= c[I_C_FREE] * v
    else:                  # case 3, fully open (on the end stop), eq 3.18
        f -= c[I_C_STOP] * v + c[I_K_STOP] * (x - c[I_LIFT])
    return v, f / c[I_MASS], dq0  # eq 3.15


@njit(cache=True)
def poppet_flow(v, q0, c):
    """Net flow through the valve, upstream to downstream, Q = Q0 + A_Va u (eq 3.11) [m^3/s]."""
    return q0 + c[I_AREA] * v


@njit(cache=True)
def poppet_flow_seated(x, v, q0, c):
    """Net flow with the displacement term of eq 3.11 only off the seat [m^3/s].

    ``Q = Q0 + A_Va u`` for ``x >= 0``, ``Q = Q0`` while the poppet is pressed into the
    seat (x < 0): the penetration of the soft end-stop contact of eq 3.16 is a contact
    artefact that displaces no fluid (see module docstring).
    """
    if x < 0.0:
        return q0
    return q0 + c[I_AREA] * v


@njit(cache=True)
def poppet_relaxation_rate(x, q0, c):
    """Local rate |d(dq0/dt)/dq0| = |q0| / (l C_D^2 a) of eq 3.14 [1/s]."""
    a = poppet_orifice_area(x, c)
    return abs(q0) / (c[I_LENGTH] * c[I_CD] * c[I_CD] * a)


@njit(cache=True)
def poppet_q0_implicit(q0, x, p_up, p_down, h, c):
    """Backward-Euler step of eq 3.14 over ``h`` [s] with a and dp frozen [m^3/s].

    Solves ``q = q0 + h (alpha - beta q|q|)`` in closed form,
    ``alpha = a dp / (rho l)``, ``beta = 1 / (2 l C_D^2 a)``: L-stable for any h.
    """
    a = poppet_orifice_area(x, c)
    alpha = a * (p_up - p_down) / (c[I_DENSITY] * c[I_LENGTH])
    beta = 1.0 / (2.0 * c[I_LENGTH] * c[I_CD] * c[I_CD] * a)
    r = q0 + h * alpha
    return 2.0 * r / (1.0 + math.sqrt(1.0 + 4.0 * h * beta * abs(r)))


@njit(cache=True)
def ideal_valve_flow(p_up, p_down, c):
    """Instantaneous "pressure-difference" valve (Figure 3.5) [m^3/s].

    Orifice equation ``Q = C_D a sqrt(2 |dp| / rho) sign(dp)`` with the full-lift area for
    dp > 0 (open) and the seal-leakage area for dp <= 0 (shut); linear below the
    transition pressure.
    """
    dp = p_up - p_down
    a = c[I_AREA_MAX] if dp > 0.0 else c[I_AREA_MIN]
    k = c[I_CD] * a * math.sqrt(2.0 / c[I_DENSITY])
    adp = abs(dp)
    if adp >= c[I_DP_TR]:
        q = k * math.sqrt(adp)
    else:
        q = k * adp / math.sqrt(c[I_DP_TR])
    return q if dp >= 0.0 else -q


class PoppetValve:
    """A passive poppet check valve (eq 3.11-3.19), Python-side wrapper.

    Parameters
    ----------
    params : PoppetValveParams
        Valve geometry, mass, spring, stops and coefficients.
    density : float
        Fluid density rho [kg/m^3].

    Attributes
    ----------
    constants : np.ndarray
        Packed constants for the compiled functions (see module docstring).
    """

    state_names = ("lift", "velocity", "orifice_flow")

    def __init__(self, params: PoppetValveParams, density: float = 850.0) -> None:
        self.params = params
        self.density = check_value("density", density, "kg/m^3")
        self.constants = poppet_constants(params, self.density)

    @classmethod
    def table_3_1(cls) -> "PoppetValve":
        """Piezo pump valve of Table 3.1 (50 kN/m spring, 1 g, 10 mm seat)."""
        return cls(PoppetValveParams.table_3_1(), 850.0)

    @classmethod
    def table_4_2(cls) -> "PoppetValve":
        """Refeeding-circuit check valve of Table 4.2."""
        return cls(PoppetValveParams.table_4_2(), 850.0)

    @property
    def resonant_frequency_hz(self) -> float:
        """Free valve resonance sqrt(k_Sp / m_Va) / (2 pi), eq 3.20 [Hz]."""
        return self.params.resonant_frequency_hz

    @property
    def leakage_area(self) -> float:
        """Seal-leakage area a_min [m^2]."""
        return float(self.constants[I_AREA_MIN])

    @property
    def full_lift_area(self) -> float:
        """Orifice area at the end stop a(x_St), eq 3.13 [m^2]."""
        return float(self.constants[I_AREA_MAX])

    def orifice_area(self, x: float | np.ndarray) -> float | np.ndarray:
        """Orifice area of eq 3.13 at lift ``x`` [m] -> [m^2] (vectorised)."""
        xs = np.asarray(x, dtype=float)
        out = np.array([poppet_orifice_area(float(xi), self.constants) for xi in xs.ravel()])
        return float(out[0]) if xs.ndim == 0 else out.reshape(xs.shape)

    def derivatives(self, state: np.ndarray, p_up: float, p_down: float) -> np.ndarray:
        """``d/dt (x, v, q0)`` for state ``(x [m], v [m/s], q0 [m^3/s])``, pressures [Pa]."""
        x, v, q0 = (float(s) for s in state)
        return np.array(poppet_derivatives(x, v, q0, float(p_up), float(p_down), self.constants))

    def flow(self, state: np.ndarray) -> float:
        """Net flow Q = Q0 + A_Va u (eq 3.11) [m^3/s]."""
        return float(poppet_flow(float(state[1]), float(state[2]), self.constants))

    def static_lift(self, p_up: float, p_down: float) -> float:
        """Lift at rest (v = 0) under a constant pressure difference, eq 3.16-3.18 [m]."""
        c = self.constants
        f = c[I_AREA] * c[I_CF] * (float(p_up) - float(p_down)) - c[I_PRELOAD]
        x = f / c[I_K_SPRING]
        if x < 0.0:
            x = f / (c[I_K_SPRING] + c[I_K_STOP])
        elif x > c[I_LIFT]:
            x = (f + c[I_K_STOP] * c[I_LIFT]) / (c[I_K_SPRING] + c[I_K_STOP])
        return float(x)

    def steady_flow(self, p_up: float, p_down: float) -> float:
        """Quasi-steady orifice flow at the static lift for pressure difference dp [m^3/s].

        The static lift balances eq 3.17 (or 3.16/3.18 on a stop) with v = 0; the flow is
        eq 3.12 with dQ0/dt = 0.
        """
        c = self.constants
        dp = float(p_up) - float(p_down)
        a = poppet_orifice_area(self.static_lift(p_up, p_down), c)
        return float(np.sign(dp) * c[I_CD] * a * math.sqrt(2.0 * abs(dp) / c[I_DENSITY]))

    def ideal_flow(self, p_up: float, p_down: float) -> float:
        """Instantaneous pressure-difference valve flow (Figure 3.5) [m^3/s]."""
        return float(ideal_valve_flow(float(p_up), float(p_down), self.constants))
