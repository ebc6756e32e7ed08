"""The piezo pump of thesis Chapter 3 and the Appendix B sizing.

A piezo stack drives a pumping chamber with a passive poppet check valve on its inlet
and on its outlet (Figure 3.3). The model:

* linear sizing: flow Q = A_Ch f d (eq 3.1), pressure-loaded flow (3.2), optimal blocking
  force F_B = 2 P A_Ch (3.3), free displacement d_Fr = 2 Q / (A_Ch f) (3.4);
* chamber: fluid, stack, radial-wall and axial-wall volumetric stiffnesses in series
  (3.5-3.10); the chamber length L of eq 3.8/3.9 is the chamber height h of Table 3.1;
* the two valves of :mod:`plants.poppet` (3.11-3.19), or the instantaneous
  "pressure-difference" valve of Figure 3.5;
* electrical (3.21) and thermal (3.22) figures.

Stack and chamber dynamics (Section 3.2.2 worked out)
-----------------------------------------------------
The thesis folds the stack's compliance into the chamber stiffness (eq 3.7) instead of
modelling the stack as a separate body. The stack is driven through its full free
stroke, ``s(t) = d_Fr / 2 (1 - cos 2 pi f t)`` (Table 3.1: "0 to 180 um"); the chamber
pressure compresses it by ``A_Ch (P - P_0) / k_Pi``, so that the loaded displacement is
``d = d_Fr (1 - P A_Ch / F_B)`` as eq 3.2 (with F_B = k_Pi d_Fr; Table 3.1: 390 kN/mm x
180 um = 70.2 kN, the P-056.90's 70 kN). Continuity of the chamber
with the total stiffness K of eq 3.10 is then

    dw/dt = A_Ch ds/dt + Q_in - Q_out,      P = P_Va + K max(w, 0)       (eq 3.5)

where w is the *stored volume* (fluid, stack and wall compression above the vapour
pressure). The thesis's "lower saturation limit" on the pressure is implemented by
letting w go negative: -w is then the volume of the vapour cavity, which must be filled
before the pressure rises again. This keeps the chamber exactly mass-conserving
(in - out = change of stored volume), which a clipped pressure integrator would not be.

Choices settled by simulation (``experiments.piezo_pump``)
----------------------------------------------------------
* cavitation: the cavity model puts the 50 kN/m flow peak at 400 Hz with a decline above,
  as the thesis reports; a saturated pressure integrator (``cavitation="clamp"``, kept
  for comparison) discards volume and moves the peak to ~1000 Hz
  (summary key ``cavitation_model_check``);
* eq 3.11's valve-face displacement is counted only off the seat
  (:func:`plants.poppet.poppet_flow_seated`); counting the soft-seat penetration too
  (``seat_displacement=True``) reverses Figure 3.12's trend for large valves
  (``seat_displacement_check``).

Integration: a compiled Dormand-Prince 5(4) with error control (``_piezo_kernel``);
:meth:`PiezoPump.simulate_reference` integrates the same right-hand side with scipy's
Radau for the tests.

Pressures are absolute. Naming: the thesis's "upstream pressure" P_Up (100 bar) is the
load at the *outlet* valve, its "downstream pressure" P_Do (10 bar) the supply at the
*inlet* valve.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from acsr.errors import SimulationError
from acsr.params import PiezoPumpParams, RotorcraftSize, check_value
from plants import _piezo_kernel as _k
from plants.poppet import PoppetValve, poppet_constants

__all__ = [
    "PiezoPump",
    "PiezoPumpResult",
    "PiezoStack",
    "PI_STACKS",
    "linear_flow",
    "loaded_displacement",
    "optimal_blocking_force",
    "free_displacement_for",
    "peak_current",
    "temperature_rise",
    "appendix_b_row",
    "SimulationError",
]

ValveModel = Literal["poppet", "ideal"]


# A diverging, non-finite or stalled integration raises the project's SimulationError
# (re-exported here so ``plants.piezo_pump.SimulationError`` is the same class).


# --------------------------------------------------------------------------------------
# Linear sizing, electrical and thermal figures (eq 3.1-3.4, 3.21, 3.22)
# --------------------------------------------------------------------------------------
def linear_flow(chamber_area: float, frequency: float, displacement: float) -> float:
    """Ideal linear flow Q = A_Ch f d (eq 3.1) [m^3/s].

    Parameters
    ----------
    chamber_area : float
        Chamber area A_Ch [m^2].
    frequency : float
        Driving frequency f [Hz].
    displacement : float
        Stack stroke d per cycle (peak to peak) [m].
    """
    a = check_value("chamber_area", chamber_area, "m^2")
    f = check_value("frequency", frequency, "Hz")
    d = check_value("displacement", displacement, "m", "nonnegative")
    return a * f * d  # eq 3.1


def loaded_displacement(free_displacement: float, pressure: float, chamber_area: float,
                        blocking_force: float) -> float:
    """Stack displacement against a chamber pressure, d = d_Fr (1 - P A_Ch / F_B) [m].

    The displacement factor of eq 3.2. Parameters: free displacement d_Fr [m], pressure
    P [Pa], chamber area A_Ch [m^2], blocking force F_B [N]. Returns 0 beyond blocking.
    """
    d = check_value("free_displacement", free_displacement, "m")
    p = check_value("pressure", pressure, "Pa", "nonnegative")
    a = check_value("chamber_area", chamber_area, "m^2")
    fb = check_value("blocking_force", blocking_force, "N")
    return max(d * (1.0 - p * a / fb), 0.0)  # eq 3.2


def optimal_blocking_force(pressure: float, chamber_area: float) -> float:
    """Blocking force maximising eq 3.2's flow, F_B = 2 P A_Ch (eq 3.3) [N]."""
    p = check_value("pressure", pressure, "Pa")
    a = check_value("chamber_area", chamber_area, "m^2")
    return 2.0 * p * a  # eq 3.3


def free_displacement_for(flow: float, chamber_area: float, frequency: float) -> float:
    """Free displacement for a required flow, d_Fr = 2 Q / (A_Ch f) (eq 3.4) [m]."""
    q = check_value("flow", flow, "m^3/s")
    a = check_value("chamber_area", chamber_area, "m^2")
    f = check_value("frequency", frequency, "Hz")
    return 2.0 * q / (a * f)  # eq 3.4


def peak_current(frequency: float, capacitance: float, voltage_amplitude: float) -> float:
    """Peak amplifier current of a capacitive stack, I = 2 pi f C V (eq 3.21) [A].

    ``voltage_amplitude`` is the amplitude V [V] of the sinusoidal drive; a stack driven
    "0 to 1000 V" has V = 500 V (this is what reproduces the thesis's 26 A and every
    Appendix B current).
    """
    f = check_value("frequency", frequency, "Hz")
    c = check_value("capacitance", capacitance, "F")
    v = check_value("voltage_amplitude", voltage_amplitude, "V")
    return 2.0 * math.pi * f * c * v  # eq 3.21


def temperature_rise(loss_per_cycle: float, frequency: float, active_volume: float,
                     heat_transfer_coefficient: float, surface: float) -> float:
    """Steady stack temperature rise, dT = U f v_Ac / (k(T) A) (eq 3.22) [K]."""
    u = check_value("loss_per_cycle", loss_per_cycle, "J/m^3")
    f = check_value("frequency", frequency, "Hz")
    v = check_value("active_volume", active_volume, "m^3")
    k = check_value("heat_transfer_coefficient", heat_transfer_coefficient, "W/(m^2 K)")
    a = check_value("surface", surface, "m^2")
    return u * f * v / (k * a)  # eq 3.22


# --------------------------------------------------------------------------------------
# Appendix B: catalogue stacks and sizing
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PiezoStack:
    """A catalogue piezo stack (PI xxP series, as listed in Appendix B).

    Attributes: name; blocking_force [N]; free_displacement [m]; capacitance [F];
    diameter [m]; length [m]; mass [kg].
    """

    name: str
    blocking_force: float
    free_displacement: float
    capacitance: float
    diameter: float
    length: float
    mass: float

    @property
    def volume(self) -> float:
        """Active (cylinder) volume pi D^2 L / 4 [m^3]."""
        return math.pi * self.diameter**2 * self.length / 4.0

    @property
    def surface(self) -> float:
        """Heat-transferring cylindrical surface pi D L [m^2]."""
        return math.pi * self.diameter * self.length


#: Catalogue data quoted in Appendix B (PI Instruments): blocking force, free
#: displacement, capacitance, diameter, length, mass. Input data, not computed.
PI_STACKS: dict[str, PiezoStack] = {
    s.name: s for s in (
        PiezoStack("P-035.80", 28e3, 120e-6, 5200e-9, 35e-3, 116e-3, 0.871),
        PiezoStack("P-045.80", 44e3, 120e-6, 8800e-9, 45e-3, 116e-3, 1.44),
        PiezoStack("P-045.90", 45e3, 180e-6, 13000e-9, 45e-3, 169e-3, 2.1),
        PiezoStack("P-056.90", 70e3, 180e-6, 21000e-9, 56e-3, 169e-3, 3.25),
    )
}

#: Appendix B's choice of catalogue stack per rotorcraft size.
APPENDIX_B_STACK = {"Light 1": "P-035.80", "Light 2": "P-045.80", "Intermediate 1": "P-045.90",
                    "Intermediate 2": "P-056.90", "Heavy": "P-056.90"}


def appendix_b_row(size: RotorcraftSize, stack: PiezoStack | None = None,
                   driving_frequency: float = 400.0, drive_voltage: float = 1000.0,
                   loss_per_cycle: float = 5e3, heat_transfer_coefficient: float = 200.0
                   ) -> dict[str, float | str | bool]:
    """One column of the Appendix B piezo pump scalability table, computed.

    Parameters
    ----------
    size : RotorcraftSize
        The rotorcraft (Appendix B inputs).
    stack : PiezoStack, optional
        Catalogue stack; default Appendix B's choice for ``size.name``.
    driving_frequency : float
        Stack driving frequency [Hz].
    drive_voltage : float
        Drive range "0 to V" [V]; the current uses the amplitude V/2 (eq 3.21).
    loss_per_cycle, heat_transfer_coefficient : float
        U [J/m^3] and k(T) [W/(m^2 K)] of eq 3.22.

    Returns
    -------
    dict
        SI values (keys carry their unit).
    """
    if stack is None:
        stack = PI_STACKS[APPENDIX_B_STACK[size.name]]
    f = check_value("driving_frequency", driving_frequency, "Hz")
    load = size.strut_stiffness * size.dynamic_stroke                 # dynamic load k x
    piston_area = load / size.max_pressure
    rod_area = math.pi * size.rod_diameter**2 / 4.0
    piston_diameter = math.sqrt(4.0 * (piston_area + rod_area) / math.pi)
    max_flow = piston_area * size.dynamic_stroke * 2.0 * math.pi * size.blade_passing_frequency
    chamber_area = math.pi * size.chamber_diameter**2 / 4.0
    displacement = max_flow / (chamber_area * f)                        # eq 3.1
    free_disp = free_displacement_for(max_flow, chamber_area, f)        # eq 3.4
    target_fb = optimal_blocking_force(size.max_pressure, chamber_area)  # eq 3.3
    current = peak_current(f, stack.capacitance, drive_voltage / 2.0)   # eq 3.21
    dtemp = temperature_rise(loss_per_cycle, f, stack.volume, heat_transfer_coefficient,
                             stack.surface)                             # eq 3.22
    return {
        "name": size.name,
        "mtow_kg": size.mtow,
        "dynamic_load_n": load,
        "piston_area_m2": piston_area,
        "rod_area_m2": rod_area,
        "piston_diameter_m": piston_diameter,
        "max_flow_m3_s": max_flow,
        "chamber_diameter_m": size.chamber_diameter,
        "chamber_area_m2": chamber_area,
        "driving_frequency_hz": f,
        "displacement_m": displacement,
        "free_displacement_m": free_disp,
        "target_blocking_force_n": target_fb,
        "stack": stack.name,
        "stack_blocking_force_n": stack.blocking_force,
        "stack_free_displacement_m": stack.free_displacement,
        "stack_capacitance_f": stack.capacitance,
        "stack_mass_kg": stack.mass,
        "current_a": current,
        "temperature_rise_k": dtemp,
        "stack_meets_blocking_force": stack.blocking_force >= target_fb,
        "stack_meets_free_displacement": stack.free_displacement >= free_disp,
    }


# --------------------------------------------------------------------------------------
# Time-domain result
# --------------------------------------------------------------------------------------
@dataclass
class PiezoPumpResult:
    """Sampled time history of one piezo pump run.

    Attributes
    ----------
    t : np.ndarray
        Sample times [s], shape (n,).
    signals : dict[str, np.ndarray]
        Named signals, each shape (n,): ``chamber_pressure`` [Pa], ``inlet_flow`` and
        ``outlet_flow`` [m^3/s] (eq 3.11 net flows, into and out of the chamber),
        ``inlet_lift``, ``outlet_lift`` [m], ``inlet_area``, ``outlet_area`` [m^2],
        ``cavity_volume`` [m^3], ``stored_volume`` [m^3] (w), ``volume_in``,
        ``volume_out`` [m^3] (cumulative), ``stack_free_displacement`` and
        ``stack_displacement`` [m] (loaded, relative to rest at the inlet pressure).
    frequency : float
        Driving frequency [Hz].
    samples_per_cycle : int
        Samples per driving period.
    valve : str
        ``"poppet"`` or ``"ideal"``.
    n_accepted, n_rejected : int
        Integrator step counters.
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    frequency: float
    samples_per_cycle: int
    valve: str
    n_accepted: int = 0
    n_rejected: int = 0
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    @property
    def n_cycles(self) -> int:
        """Whole driving cycles simulated."""
        return (len(self.t) - 1) // self.samples_per_cycle

    def _window(self, skip_cycles: int) -> tuple[int, int]:
        if not 0 <= skip_cycles < self.n_cycles:
            raise ValueError(f"skip_cycles = {skip_cycles} cycles must lie in [0, {self.n_cycles})")
        return skip_cycles * self.samples_per_cycle, self.n_cycles * self.samples_per_cycle

    def mean_outlet_flow(self, skip_cycles: int) -> float:
        """Mean delivered flow over whole cycles after ``skip_cycles`` [m^3/s]."""
        i0, i1 = self._window(skip_cycles)
        v = self.signals["volume_out"]
        return float((v[i1] - v[i0]) / (self.t[i1] - self.t[i0]))

    def mean_inlet_flow(self, skip_cycles: int) -> float:
        """Mean drawn flow over whole cycles after ``skip_cycles`` [m^3/s]."""
        i0, i1 = self._window(skip_cycles)
        v = self.signals["volume_in"]
        return float((v[i1] - v[i0]) / (self.t[i1] - self.t[i0]))

    def cycle(self, k: int) -> slice:
        """Sample slice of cycle ``k`` (both ends included)."""
        n = self.samples_per_cycle
        if not 0 <= k < self.n_cycles:
            raise ValueError(f"cycle k = {k} must lie in [0, {self.n_cycles})")
        return slice(k * n, (k + 1) * n + 1)


# --------------------------------------------------------------------------------------
# The pump
# --------------------------------------------------------------------------------------
class PiezoPump:
    """Piezo pump of Chapter 3: chamber, stack and two poppet check valves.

    Parameters
    ----------
    params : PiezoPumpParams
        Stack, chamber, fluid, pressures and valve (``PiezoPumpParams.table_3_1()``).
    seat_displacement : bool
        Count the valve-face displacement A_Va u of eq 3.11 also while a poppet is pressed
        into its seat (eq 3.11 read literally). Default False: the soft end-stop
        penetration of eq 3.16 displaces no fluid (see :mod:`plants.poppet`; settled by
        simulation in ``experiments.piezo_pump``, key ``seat_displacement_check``).
    cavitation : {"cavity", "clamp"}
        ``"cavity"`` (default): below the vapour pressure a vapour cavity opens and must be
        refilled, volume is conserved. ``"clamp"``: the pressure integrator saturates at
        the vapour pressure and the missing volume is discarded (a Simulink saturated
        integrator, one reading of Section 3.2.2); kept for comparison.

    Raises
    ------
    ValueError
        If the supply pressure is not above the vapour pressure, or the load pressure is
        not above the supply (the pump must lift the fluid), naming field, value, unit.
    """

    state_names = ("stored_volume", "inlet_lift", "inlet_velocity", "inlet_orifice_flow",
                   "outlet_lift", "outlet_velocity", "outlet_orifice_flow", "volume_in",
                   "volume_out")

    def __init__(self, params: PiezoPumpParams, seat_displacement: bool = False,
                 cavitation: Literal["cavity", "clamp"] = "cavity") -> None:
        if not isinstance(params, PiezoPumpParams):
            raise ValueError(f"params must be a PiezoPumpParams, got {type(params).__name__}")
        if params.downstream_pressure <= params.vapour_pressure:
            raise ValueError(
                f"PiezoPumpParams.downstream_pressure = {params.downstream_pressure} Pa must "
                f"exceed vapour_pressure = {params.vapour_pressure} Pa")
        if params.upstream_pressure <= params.downstream_pressure:
            raise ValueError(
                f"PiezoPumpParams.upstream_pressure = {params.upstream_pressure} Pa must "
                f"exceed downstream_pressure = {params.downstream_pressure} Pa")
        self.params = params
        self.seat_displacement = bool(seat_displacement)
        if cavitation not in ("cavity", "clamp"):
            raise ValueError(f"cavitation = {cavitation!r} must be 'cavity' or 'clamp'")
        self.cavitation = cavitation
        self.valve = PoppetValve(params.valve, params.density)

    @classmethod
    def table_3_1(cls) -> "PiezoPump":
        """The Table 3.1 pump (P-056.90P stack, 56 mm chamber, 50 kN/m 1 g valves)."""
        return cls(PiezoPumpParams.table_3_1())

    def replace(self, **changes) -> "PiezoPump":
        """A pump with some parameters changed; ``valve_<field>=`` changes the valves.

        ``seat_displacement=`` and ``cavitation=`` switch the model readings (see the
        class docstring).
        """
        seat = bool(changes.pop("seat_displacement", self.seat_displacement))
        cavitation = changes.pop("cavitation", self.cavitation)
        valve_changes = {k[6:]: v for k, v in changes.items() if k.startswith("valve_")}
        pump_changes = {k: v for k, v in changes.items() if not k.startswith("valve_")}
        p = self.params
        for name, obj in [(k, p) for k in pump_changes] + [(k, p.valve) for k in valve_changes]:
            if name not in {f.name for f in dataclasses.fields(obj)}:
                raise ValueError(f"{type(obj).__name__} has no field {name!r}")
        if valve_changes:
            pump_changes["valve"] = dataclasses.replace(p.valve, **valve_changes)
        return PiezoPump(dataclasses.replace(p, **pump_changes), seat, cavitation)

    # -- chamber (eq 3.5-3.10) ---------------------------------------------------------
    @property
    def chamber_area(self) -> float:
        """A_Ch [m^2]."""
        return self.params.chamber_area

    @property
    def chamber_volume(self) -> float:
        """V = A_Ch h [m^3]."""
        return self.params.chamber_area * self.params.chamber_height

    @property
    def stiffness_components(self) -> dict[str, float]:
        """Volumetric stiffnesses K_Fl, K_Pi, K_Ra, K_Ax (eq 3.6-3.9) [Pa/m^3]."""
        p = self.params
        a = p.chamber_area
        length = p.chamber_height  # L of eq 3.8/3.9 is the chamber height
        return {
            "fluid": p.bulk_modulus / self.chamber_volume,                       # eq 3.6
            "stack": p.stack_stiffness / a**2,                                    # eq 3.7
            "radial": 4.0 * p.wall_modulus * p.wall_thickness
            / (math.pi * p.chamber_diameter**3 * length),                          # eq 3.8
            "axial": p.wall_modulus * math.pi * p.chamber_diameter * p.wall_thickness
            / (length * a**2),                                                     # eq 3.9
        }

    @property
    def total_stiffness(self) -> float:
        """Total chamber volumetric stiffness K, components in series (eq 3.10) [Pa/m^3]."""
        return 1.0 / sum(1.0 / k for k in self.stiffness_components.values())  # eq 3.10

    # -- linear figures ------------------------------------------------------------------
    def loaded_displacement(self, pressure: float | None = None) -> float:
        """Stack stroke against ``pressure`` (default the load P_Up), eq 3.2 [m]."""
        p = self.params
        pr = p.upstream_pressure if pressure is None else pressure
        return loaded_displacement(p.free_displacement, pr, p.chamber_area, p.blocking_force)

    def ideal_flow(self, pressure: float | None = None, frequency: float | None = None) -> float:
        """Linear flow A_Ch f d with the loaded stroke (eq 3.1 with 3.2) [m^3/s]."""
        f = self.params.driving_frequency if frequency is None else frequency
        return linear_flow(self.chamber_area, f, self.loaded_displacement(pressure))

    def peak_current(self) -> float:
        """Amplifier peak current at the drive amplitude V/2 (eq 3.21) [A]."""
        p = self.params
        return peak_current(p.driving_frequency, p.capacitance, p.drive_voltage / 2.0)

    def temperature_rise(self) -> float:
        """Stack temperature rise (eq 3.22) [K]."""
        p = self.params
        return temperature_rise(p.loss_per_cycle, p.driving_frequency, p.stack_volume,
                                p.heat_transfer_coefficient, p.stack_surface)

    # -- time domain ---------------------------------------------------------------------
    def _pack(self, valve: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if valve not in ("poppet", "ideal"):
            raise ValueError(f"valve = {valve!r} must be 'poppet' or 'ideal'")
        p = self.params
        c = np.zeros(_k.N_PUMP)
        c[_k.J_AREA] = p.chamber_area
        c[_k.J_K] = self.total_stiffness
        c[_k.J_P_VAP] = p.vapour_pressure
        c[_k.J_P_IN] = p.downstream_pressure
        c[_k.J_P_OUT] = p.upstream_pressure
        c[_k.J_HALF_STROKE] = 0.5 * p.free_displacement
        c[_k.J_OMEGA] = 2.0 * math.pi * p.driving_frequency
        c[_k.J_IDEAL] = 1.0 if valve == "ideal" else 0.0
        c[_k.J_SEAT] = 1.0 if self.seat_displacement else 0.0
        c[_k.J_CLAMP] = 1.0 if self.cavitation == "clamp" else 0.0
        cv = poppet_constants(p.valve, p.density)
        return c, cv, cv.copy()

    def initial_state(self, valve: ValveModel = "poppet") -> np.ndarray:
        """At rest: chamber at the supply pressure, valves at their static lifts [SI]."""
        p = self.params
        y = np.zeros(_k.N_STATE)
        y[0] = (p.downstream_pressure - p.vapour_pressure) / self.total_stiffness
        if valve == "poppet":
            p_in, p_out = p.downstream_pressure, p.upstream_pressure
            y[4] = self.valve.static_lift(p_in, p_out)
            y[6] = self.valve.steady_flow(p_in, p_out)
        return y

    def _tolerances(self, rtol: float) -> np.ndarray:
        p = self.params
        q_scale = linear_flow(p.chamber_area, p.driving_frequency, p.free_displacement)
        w_scale = p.upstream_pressure / self.total_stiffness
        x_scale = p.valve.max_lift
        v_scale = x_scale * 2.0 * math.pi * max(p.driving_frequency, p.valve.resonant_frequency_hz)
        tol = np.array([w_scale, x_scale, v_scale, q_scale, x_scale, v_scale, q_scale,
                        w_scale, w_scale])
        return tol * rtol

    def simulate(self, n_cycles: int = 30, samples_per_cycle: int = 200,
                 valve: ValveModel = "poppet", rtol: float = 1e-6,
                 max_steps: int = 50_000_000) -> PiezoPumpResult:
        """Integrate the pump from rest for whole driving cycles (compiled, adaptive).

        Parameters
        ----------
        n_cycles : int
            Driving cycles to simulate.
        samples_per_cycle : int
            Output samples per driving period.
        valve : {"poppet", "ideal"}
            Poppet valves (eq 3.11-3.19) or instantaneous pressure-difference valves.
        rtol : float
            Relative tolerance [-]; absolute tolerances are ``rtol`` times each state's
            natural scale.
        max_steps : int
            Step budget; exceeding it raises :class:`SimulationError`.

        Returns
        -------
        PiezoPumpResult
        """
        n_cycles = int(check_value("n_cycles", n_cycles, "cycles"))
        samples_per_cycle = int(check_value("samples_per_cycle", samples_per_cycle, "1/cycle"))
        rtol = check_value("rtol", rtol, "-")
        c, cin, cout = self._pack(valve)
        f = self.params.driving_frequency
        t_out = np.arange(n_cycles * samples_per_cycle + 1) / (samples_per_cycle * f)
        y0 = self.initial_state(valve)
        atol = self._tolerances(rtol)
        h_max = 1.0 / (20.0 * f)
        Y, status, t_fail, n_acc, n_rej = _k.integrate(y0, t_out, c, cin, cout, rtol, atol,
                                                       h_max, int(max_steps))
        if status != _k.OK or not np.all(np.isfinite(Y)):
            reason = {_k.NON_FINITE: "non-finite state", _k.STEP_TOO_SMALL: "step size underflow",
                      _k.TOO_MANY_STEPS: "step budget exhausted"}.get(status, "non-finite output")
            i = min(int(np.searchsorted(t_out, t_fail)), len(t_out) - 1)
            raise SimulationError(
                f"piezo pump integration failed ({reason}) at t = {t_fail:.6e} s; last "
                f"state {dict(zip(self.state_names, Y[max(i - 1, 0)].tolist()))}")
        return self._result(t_out, Y, c, cin, cout, samples_per_cycle, valve, n_acc, n_rej)

    def _result(self, t, Y, c, cin, cout, spc, valve, n_acc=0, n_rej=0) -> PiezoPumpResult:
        out = np.array([_k.outputs(y, c, cin, cout) for y in Y])
        p = self.params
        s = 0.5 * p.free_displacement * (1.0 - np.cos(2.0 * math.pi * p.driving_frequency * t))
        sig = {
            "chamber_pressure": out[:, 0],
            "inlet_flow": out[:, 1],
            "outlet_flow": out[:, 2],
            "inlet_area": out[:, 3],
            "outlet_area": out[:, 4],
            "cavity_volume": out[:, 5],
            "stored_volume": Y[:, 0].copy(),
            "inlet_lift": Y[:, 1].copy(),
            "outlet_lift": Y[:, 4].copy(),
            "volume_in": Y[:, 7].copy(),
            "volume_out": Y[:, 8].copy(),
            "stack_free_displacement": s,
            "stack_displacement": s - p.chamber_area * (out[:, 0] - p.downstream_pressure)
            / p.stack_stiffness,
        }
        return PiezoPumpResult(t=t, signals=sig, frequency=p.driving_frequency,
                               samples_per_cycle=spc, valve=valve, n_accepted=n_acc,
                               n_rejected=n_rej)

    def simulate_reference(self, n_cycles: int = 3, samples_per_cycle: int = 200,
                           valve: ValveModel = "poppet", rtol: float = 1e-9,
                           method: str = "Radau") -> PiezoPumpResult:
        """The same model integrated by ``scipy.integrate.solve_ivp`` (reference, slow)."""
        from scipy.integrate import solve_ivp

        c, cin, cout = self._pack(valve)
        f = self.params.driving_frequency
        t_out = np.arange(int(n_cycles) * int(samples_per_cycle) + 1) / (samples_per_cycle * f)
        y0 = self.initial_state(valve)
        atol = self._tolerances(rtol)
        sol = solve_ivp(_k.rhs_vector, (t_out[0], t_out[-1]), y0, method=method, t_eval=t_out,
                        args=(c, cin, cout), rtol=rtol, atol=atol, max_step=1.0 / (20.0 * f))
        if not sol.success:
            raise SimulationError(f"solve_ivp failed: {sol.message}")
        return self._result(t_out, sol.y.T, c, cin, cout, int(samples_per_cycle), valve,
                            int(sol.nfev), 0)

    def mean_flow(self, n_cycles: int = 30, skip_cycles: int = 15, valve: ValveModel = "poppet",
                  samples_per_cycle: int = 50, rtol: float = 1e-6) -> float:
        """Mean delivered flow over the cycles after the start-up transient [m^3/s]."""
        r = self.simulate(n_cycles, samples_per_cycle, valve, rtol)
        return r.mean_outlet_flow(skip_cycles)
