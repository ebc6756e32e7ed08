"""controllers: what controls. Each follows acsr.protocols.Controller.

ManualSearch              the thesis's magnitude/phase grid search (baseline)
KalmanHarmonicEstimator   filterpy Kalman estimate of harmonic sine/cosine coefficients
SecondaryPath             per-harmonic complex T-matrix: model, user array, or identified online
FxLMS                     filtered-x LMS on harmonic references
HHC                       frequency-domain higher-harmonic control
QPAllocator               HHC update as a constrained convex problem (cvxpy)
Passive                   offset torque only
Supervisor                ride-through and re-engagement settings of FxLMS / HHC / QPAllocator
"""

from acsr._lazy import lazy_exports

_EXPORTS = {
    "ManualSearch": "manual_search",
    "KalmanHarmonicEstimator": "kalman",
    "SecondaryPath": "secondary_path",
    "FxLMS": "fxlms",
    "HHC": "hhc",
    "QPAllocator": "qp",
    "Passive": "passive",
    "Supervisor": "_harmonic",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
