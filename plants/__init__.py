"""plants: what is controlled.

ZeroDOF, SingleDOF          linear Resonant EHA models, python-control TFs (eq 4.1-4.13)
baseline_strut_force        the baseline strut of eq 6.1
LinearPlant                 a linear model wrapped as a sampled-data Plant for the loop
ResonantEHA                 the nonlinear physical EHA (Chapter 4.4, 5.2) and its linearisation
PlantDivergedError          raised by ResonantEHA when a run diverges (names time and state)
simulate_batch              N parameter-varied ResonantEHA plants in one compiled call
LaneBlocks                  many runs' plant blocks on the lane kernel (batched closed loops)
freqresp                    C (sI - A)^-1 B + D of a state-space model at frequencies [Hz]
PoppetValve                 passive poppet check valve (eq 3.11-3.19), shared component
PiezoPump                   the Chapter 3 piezo pump
GearboxAirframe             four Resonant EHA struts under a rigid gearbox on a modal fuselage
FuselageModes, OtherPath    its elastic-mode data and other-path (aerodynamic) disturbance
hub_load_scenario           a Scenario carrying hub loads per order (force-input form)
TwoMassStrut                one strut + EHA between quarter gearbox and fuselage masses (§4.1)

Studies that settle the thesis's open questions by simulation (:mod:`plants.studies`):

passive_fundamental         passive F_net fundamental phasor and RMS at one frequency
piston_leakage_study        Table 4.2's vs Table 5.2's piston leakage (passive minimum)
free_play_study             eq 5.5's theta_Fp vs Figure 5.15's 40 deg gross rotation
shaft_torque_model          linearised pump-shaft torque model tau = A z + B T
identify_shaft_torque_model the same identified from two open-loop runs
ShaftModelPlant             a plant publishing one of those models to controllers
default_plant               the proof-of-concept plant of the controller experiments

Modules: ``eha`` (the model; STATE_NAMES, OUTPUT_NAMES, TYPICAL_MAGNITUDE), ``batch``,
``studies``, ``linear``, ``linear_plant``, ``poppet``, ``piezo_pump``. The private
modules behind them: ``_eha_layout`` (parameter packing, state names and scales),
``_eha_linear`` (linearisation, secondary path, shaft-torque model), the compiled kernels
``_eha_kernel``, ``_eha_lanes``, ``_piezo_kernel``, ``_airframe_kernel``, built from one
EHA right-hand side ``_eha_rhs``, one tableau ``_tableau`` and one stepper ``_dp5``
(``_components`` the physics); ``_modal`` (the real block-diagonal form in which the
linear airframe is stepped). The numba cache is keyed on all sources (:mod:`acsr.nbcache`).
"""

import os as _os

from acsr import lazy_exports
from acsr import nbcache as _nbcache

# before any module of this package compiles: its numba cache keyed on every source a
# kernel compiles in (acsr.nbcache)
_nbcache.register_root(_os.path.dirname(_os.path.abspath(__file__)), __name__)

_EXPORTS = {
    "ZeroDOF": "linear",
    "SingleDOF": "linear",
    "baseline_strut_force": "linear",
    "LinearPlant": "linear_plant",
    "ResonantEHA": "eha",
    "PlantDivergedError": "eha",
    "simulate_batch": "batch",
    "LaneBlocks": "batch",
    "freqresp": "_eha_linear",
    "PoppetValve": "poppet",
    "PiezoPump": "piezo_pump",
    "passive_fundamental": "studies",
    "piston_leakage_study": "studies",
    "free_play_study": "studies",
    "shaft_torque_model": "studies",
    "identify_shaft_torque_model": "studies",
    "ShaftModelPlant": "studies",
    "default_plant": "studies",
    "GearboxAirframe": "airframe",
    "FuselageModes": "airframe",
    "OtherPath": "airframe",
    "hub_load_scenario": "airframe",
    "TwoMassStrut": "two_mass",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
