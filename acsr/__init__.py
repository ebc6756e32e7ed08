"""acsr: adaptive vibration control of helicopter struts with a Resonant EHA.

The core vocabulary and the closed loop. Public names:

simulate(plant, controller, scenario, ...) -> Result
                                  sampled-data closed loop (acsr.loop)
Scenario                          gearbox excitation and rotor speed (acsr.scenarios)
Result                            named signals, harmonics, save/load (acsr.results)
ControllerInfo, Controller, Plant, Drive
                                  the contracts (acsr.protocols)
SimulationError, CommandError     a diverging or non-finite run, a bad command (acsr.errors)
params, units, metrics            modules: parameter sets, unit helpers, metrics
to_jsonable, pyplot               JSON conversion, headless pyplot (shared I/O helpers)
atomic_path, atomic_write_text, atomic_write_bytes
                                  atomic file writes (temporary file beside the target, rename)
lazy_exports                      PEP 562 lazy re-export for the packages' __init__s
"""

from acsr._lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    "simulate": "loop",
    "SimulationError": "errors",
    "CommandError": "errors",
    "to_jsonable": "_io",
    "pyplot": "_io",
    "atomic_path": "_io",
    "atomic_write_text": "_io",
    "atomic_write_bytes": "_io",
    "Scenario": "scenarios",
    "Result": "results",
    "ControllerInfo": "protocols",
    "Controller": "protocols",
    "Plant": "protocols",
    "Drive": "protocols",
}
__all__ = sorted(_EXPORTS) + ["__version__", "lazy_exports"]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
