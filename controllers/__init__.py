"""controllers: what controls. Each follows acsr.protocols.Controller.

ManualSearch              the thesis's magnitude/phase grid search (baseline)
KalmanHarmonicEstimator   filterpy Kalman estimate of harmonic sine/cosine coefficients
SecondaryPath             per-harmonic complex T-matrix: model, user array, or identified online
FxLMS                     filtered-x LMS on harmonic references
HHC                       frequency-domain higher-harmonic control
QPAllocator               HHC update as a constrained convex problem (cvxpy)
Passive                   offset torque only
AdaptationLoop            HHC / FxLMS adaptation loop per harmonic as python-control systems

Building blocks, for new controllers and for analysing these ones:

ControllerBase            reset/step/diagnostics skeleton of the simple controllers
HarmonicControllerBase    shared machinery of FxLMS, HHC and QPAllocator
DivergenceWatchdog        per-revolution residual watchdog with offset-only fallback
synthesise                command offset + sum_k Re{u_k e^{i k phi}} at one phase
project_to_limits         worst-case peak / RMS projection of the harmonic phasors
zoh_factor                zero-order-hold factor of the sampled command per frequency
simulate_quasi_static     steady-state harmonic iteration z_k = d_k + T_k u_k (no plant)
Supervisor                ride-through and re-engagement settings of FxLMS / HHC / QPAllocator
ActuatorFailureDetector   lost actuator from the block-rate innovation of the sensor phasors
ModelFailureDetector      lost actuator from the residual of the internal model (time domain)
CommandResponseModel      internal model: the sensors' response to the controller's commands
power_limited_rms_torque  RMS torque bound from a mean electrical power limit (BLDC, eq 4.16-4.17)
uniform_scale, clipped_phasors
                          HHC "scaled to the limit" / the harmonic content of a clipped command
"""

import os as _os

from acsr import lazy_exports
from acsr import nbcache as _nbcache

# before any module of this package compiles: its numba cache keyed on every source a
# kernel compiles in (acsr.nbcache)
_nbcache.register_root(_os.path.dirname(_os.path.abspath(__file__)), __name__)

_EXPORTS = {
    "ManualSearch": "manual_search",
    "KalmanHarmonicEstimator": "kalman",
    "SecondaryPath": "secondary_path",
    "FxLMS": "fxlms",
    "HHC": "hhc",
    "QPAllocator": "qp",
    "Passive": "passive",
    "AdaptationLoop": "adaptation_loop",
    "ControllerBase": "_base",
    "HarmonicControllerBase": "_harmonic",
    "DivergenceWatchdog": "_harmonic",
    "synthesise": "_harmonic",
    "project_to_limits": "_harmonic",
    "zoh_factor": "_harmonic",
    "simulate_quasi_static": "_harmonic",
    "Supervisor": "_harmonic",
    "ActuatorFailureDetector": "_mimo",
    "ModelFailureDetector": "_mimo",
    "CommandResponseModel": "_mimo",
    "power_limited_rms_torque": "_mimo",
    "uniform_scale": "_mimo",
    "clipped_phasors": "_mimo",
    "TMatrixIdentifier": "tmatrix_id",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
