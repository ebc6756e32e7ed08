"""The nonlinear Resonant EHA as a python-control ``NonlinearIOSystem``.

:func:`to_nlsys` wraps the compiled right-hand side :func:`plants._eha_kernel.rhs_core`
(the one the plant's own integrator evaluates) as ``updfcn(t, x, u, params)`` /
``outfcn(t, x, u, params)`` with named signals, so that the plant can be wired to other
systems with ``ct.interconnect`` and simulated with ``ct.input_output_response`` (which
integrates it with ``scipy.integrate.solve_ivp``). The plant's own integrator stays the
fast path (compiled Dormand-Prince with kink location, two orders of magnitude faster
than any ``solve_ivp`` over this right-hand side: docs/performance.md); this one is for
composition and for checking.

States: the plant's first 24 state entries (``STATE_NAMES[:24]``: mechanics, chambers,
check valves, energy accumulators) -- the remaining three (piston position and velocity
held for the outputs, last step size) belong to the plant's integrator, not to the
dynamics. Inputs: the motor torque command ``T`` [N m] and, unless a scenario is given,
the gearbox (piston) displacement ``x`` [m] and velocity ``x_dot`` [m/s]; with a scenario
the drive is evaluated from it at time ``t`` (its rotor-speed schedule included), exactly
as the plant does. Outputs: ``OUTPUT_NAMES`` (units in :class:`plants.ResonantEHA`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from plants import _eha_kernel as K

__all__ = ["N_DYN", "to_nlsys"]

#: Number of dynamic states of the system (``STATE_NAMES[:N_DYN]``).
N_DYN = K.S_X


def _drive_of(scenario: Any):
    """``t -> (x, x_dot)`` of a scenario's gearbox displacement [m, m/s]."""
    orders = np.asarray(scenario.orders, float)
    amps = np.asarray(scenario.amplitudes, float)
    phases = np.asarray(scenario.phases, float)

    def drive(t: float) -> tuple[float, float]:
        phi = float(scenario.phase(t))
        w = float(scenario.omega(t))
        arg = orders * phi + phases
        return (float(np.sum(amps * np.sin(arg))),
                float(np.sum(amps * orders * w * np.cos(arg))))

    return drive


def to_nlsys(plant: Any, scenario: Any = None, name: str | None = None) -> Any:
    """``plant`` as a ``control.NonlinearIOSystem`` (module docstring).

    Parameters
    ----------
    plant : ResonantEHA
        The plant; its packed parameter vector is copied (later ``with_options`` copies
        do not affect the system).
    scenario : Scenario or None
        Drive the piston from this scenario's displacement (inputs: ``T`` only); None:
        ``x`` and ``x_dot`` are inputs.
    name : str or None
        System name (default ``plant.name`` or ``"resonant_eha"``).

    Returns
    -------
    control.NonlinearIOSystem
        Continuous time. The plant's initial state for a scenario is
        ``plant.reset(scenario)[:sys.nstates]``.
    """
    import control as ct

    from plants.eha import STATE_NAMES

    p = np.array(plant.parameter_vector, dtype=float)
    n_dyn = N_DYN
    y = np.zeros(K.N_STATE)
    dy = np.empty(K.N_STATE)
    out = np.empty(K.N_OUT)
    drive = None if scenario is None else _drive_of(scenario)

    def evaluate(t: float, x: np.ndarray, u: np.ndarray) -> None:
        y[:n_dyn] = x
        if drive is None:
            xv, xdv = float(u[1]), float(u[2])
        else:
            xv, xdv = drive(t)
        y[K.S_X] = xv
        y[K.S_XD] = xdv
        K.rhs_core(y, dy, p, float(u[0]), xv, xdv, out)

    def updfcn(t, x, u, params):
        evaluate(t, x, u)
        return dy[:n_dyn].copy()

    def outfcn(t, x, u, params):
        evaluate(t, x, u)
        return out.copy()

    inputs = ["T"] if drive is not None else ["T", "x", "x_dot"]
    return ct.nlsys(updfcn, outfcn, inputs=inputs, outputs=list(K.OUTPUT_NAMES),
                   states=list(STATE_NAMES[:n_dyn]),
                   name=name or getattr(plant, "name", None) or "resonant_eha")
