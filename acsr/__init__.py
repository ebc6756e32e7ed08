"""acsr: adaptive vibration control of helicopter struts with a Resonant EHA.

The core vocabulary and the closed loop. Public names:

simulate(plant, controller, scenario, ...) -> Result   sampled-data closed loop (acsr.loop)
Scenario                                               gearbox excitation and rotor speed (acsr.scenarios)
Result                                                 named signals, harmonics, save/load (acsr.results)
ControllerInfo, Controller, Plant, Drive               the contracts (acsr.protocols)
SimulationError                                        a diverging or non-finite run
params, units, metrics                                 modules: parameter sets, unit helpers, metrics
"""

from acsr._lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    "simulate": "loop",
    "SimulationError": "errors",
    "Scenario": "scenarios",
    "Result": "results",
    "ControllerInfo": "protocols",
    "Controller": "protocols",
    "Plant": "protocols",
    "Drive": "protocols",
}
__all__ = sorted(_EXPORTS) + ["__version__"]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
