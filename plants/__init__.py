"""plants: what is controlled.

ZeroDOF, SingleDOF          linear Resonant EHA models, python-control TFs (eq 4.1-4.13)
baseline_strut_force        the baseline strut of eq 6.1
LinearPlant                 a linear model wrapped as a sampled-data Plant for the loop
ResonantEHA                 the nonlinear physical EHA (Chapter 4.4, 5.2) and its linearisation
PlantDivergedError          raised by ResonantEHA when a run diverges (names time and state)
simulate_batch              N parameter-varied ResonantEHA plants in one compiled call
PoppetValve                 passive poppet check valve (eq 3.11-3.19), shared component
PiezoPump                   the Chapter 3 piezo pump
GearboxAirframe             four Resonant EHA struts under a rigid gearbox on a modal fuselage
FuselageModes, OtherPath    its elastic-mode data and other-path (aerodynamic) disturbance
hub_load_scenario           a Scenario carrying hub loads per order (force-input form)
TwoMassStrut                one strut + EHA between quarter gearbox and fuselage masses (§4.1)
"""

from acsr._lazy import lazy_exports

_EXPORTS = {
    "ZeroDOF": "linear",
    "SingleDOF": "linear",
    "baseline_strut_force": "linear",
    "LinearPlant": "linear_plant",
    "ResonantEHA": "eha",
    "PlantDivergedError": "eha",
    "simulate_batch": "eha",
    "PoppetValve": "poppet",
    "PiezoPump": "piezo_pump",
    "GearboxAirframe": "airframe",
    "FuselageModes": "airframe",
    "OtherPath": "airframe",
    "hub_load_scenario": "airframe",
    "TwoMassStrut": "two_mass",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
