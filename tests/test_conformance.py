"""Conformance of every exported plant and controller (Gymnasium env_checker style).

The classes are discovered from the public names (``__all__``) of :mod:`plants` and
:mod:`controllers`, so a plant or controller added later is covered automatically. Every
exported name must import (an import error fails collection, it is never skipped); an
exported name that is not a Plant / Controller (a transfer-function model, an estimator,
a study, a helper) is left out at collection. Construction: ``FACTORIES`` for classes that
need arguments, otherwise the first of ``cls()``, ``cls.proof_of_concept()``,
``cls.table_6_1()`` that works; a class none of them builds fails (add it to
``FACTORIES``).

Checks
------
plants: protocol attributes; names are tuples of str, sensors a subset of outputs;
``reset`` gives a finite 1-D state of ``len(state_names)``; ``advance`` keeps the shapes;
same seed -> identical Result; repeated ``reset`` on one instance -> identical run;
``advance_many`` (if any) equals the ``advance`` loop; no NaN; ``controller_info_data``
is a dict whose ``secondary_path`` (if any) returns (m, n_sensors, n_actuators).
controllers: protocol methods; run on a reference plant with noise: commands of shape
(n_actuators,), finite, within the torque limit (``simulate`` raises otherwise); same seed
-> identical commands with a fresh instance and after a second ``reset`` of the same
instance; ``diagnostics()`` is a dict of JSON-able values without NaN.
"""

from __future__ import annotations

import importlib
import inspect
import json
import math

import numpy as np
import pytest

import controllers
import plants
from acsr import Scenario, simulate
from acsr.loop import controller_info
from acsr.protocols import Controller, ControllerInfo, Plant


def _linear_plant():
    from plants import LinearPlant, SingleDOF

    return LinearPlant(SingleDOF.table_6_1())


FACTORIES = {
    "LinearPlant": _linear_plant,
}
_CLASSMETHODS = ("proof_of_concept", "table_6_1", "default")


_PLANT_ATTRS = ("input_names", "output_names", "sensor_names", "state_names", "reset",
                "advance", "controller_info_data")
_CONTROLLER_ATTRS = ("reset", "step", "diagnostics")


def _is_plant_class(cls) -> bool:
    return isinstance(cls, type) and all(hasattr(cls, a) for a in _PLANT_ATTRS)


def _is_controller_class(cls) -> bool:
    if not isinstance(cls, type) or not all(hasattr(cls, a) for a in _CONTROLLER_ATTRS):
        return False
    params = list(inspect.signature(cls.step).parameters)
    return len(params) == 5  # self, t, rotor_phase, rotor_speed, measurement


def _discover(package, is_kind):
    """Exported names (``package.__all__``) for which ``is_kind`` holds; importing each
    is part of the check (an import error fails collection)."""
    out = []
    for name in sorted(package.__all__):
        if is_kind(getattr(package, name)):  # else a model, estimator, study or helper
            out.append(pytest.param(package.__name__, name, id=name))
    return out


def _load(package_name: str, name: str):
    return getattr(importlib.import_module(package_name), name)


def _factory(name: str, cls):
    if name in FACTORIES:
        return FACTORIES[name]
    errors = []
    for maker in [cls] + [getattr(cls, m) for m in _CLASSMETHODS if hasattr(cls, m)]:
        try:
            maker()
            return maker
        except (TypeError, ValueError) as exc:
            errors.append(f"{getattr(maker, '__name__', maker)}: {exc}")
    pytest.fail(f"cannot construct {name} without arguments ({'; '.join(errors)}); add it "
                "to FACTORIES")



SCENARIO = Scenario(duration_s=0.1, noise=5.0, seed=11)


@pytest.mark.parametrize("package_name, name", _discover(plants, _is_plant_class))
def test_plant_conformance(package_name, name):
    _check_plant(_factory(name, _load(package_name, name)))


def _eha_variant(**kwargs):
    def make():
        from plants import ResonantEHA

        if kwargs.get("circuit") == "refeeding":
            return ResonantEHA.table_4_2()
        return ResonantEHA.proof_of_concept(**kwargs)

    return make


#: Further configurations of exported plants worth checking (factories).
PLANT_VARIANTS = {
    "ResonantEHA-refeeding-table_4_2": _eha_variant(circuit="refeeding"),
    "ResonantEHA-voltage-mode": _eha_variant(motor_mode="voltage"),
    "LinearPlant-zero-dof": lambda: plants.LinearPlant(plants.ZeroDOF.table_6_1()),
}


@pytest.mark.parametrize("variant", sorted(PLANT_VARIANTS))
def test_plant_variant_conformance(variant):
    _check_plant(PLANT_VARIANTS[variant])


def _check_plant(make):
    plant = make()
    assert isinstance(plant, Plant)
    for attr in ("input_names", "output_names", "sensor_names", "state_names"):
        names = getattr(plant, attr)
        assert isinstance(names, tuple) and names and all(isinstance(s, str) for s in names), attr
        assert len(set(names)) == len(names), f"{attr} has duplicates"
    assert set(plant.sensor_names) <= set(plant.output_names)
    assert "F_net" in plant.output_names

    state = plant.reset(SCENARIO)
    assert isinstance(state, np.ndarray) and state.ndim == 1
    assert state.shape == (len(plant.state_names),) and np.isfinite(state).all()
    drive = SCENARIO.drive(0.0, 2 * math.pi * 20.0)
    cmd = np.full(len(plant.input_names), SCENARIO.offset_torque_nm)
    s1, y1 = plant.advance(state.copy(), 0.0, 5e-4, cmd, drive)
    assert s1.shape == state.shape and y1.shape == (len(plant.output_names),)
    assert np.isfinite(s1).all() and np.isfinite(y1).all()

    data = plant.controller_info_data()
    assert isinstance(data, dict)
    if data.get("secondary_path") is not None:
        g = np.asarray(data["secondary_path"](np.array([10.0, 20.0])))
        assert g.shape == (2, len(plant.sensor_names), len(plant.input_names))
        assert np.isfinite(g).all()

    # same seed -> same result with a fresh instance; reset -> same run on one instance
    a = simulate(plant, None, SCENARIO)
    b = simulate(make(), None, SCENARIO)
    c = simulate(plant, None, SCENARIO)
    for name_ in a.names:
        np.testing.assert_array_equal(a[name_], b[name_])
        np.testing.assert_array_equal(a[name_], c[name_])
        assert np.isfinite(a[name_]).all(), name_
    # advance_many must equal the advance loop
    if hasattr(plant, "advance_many"):
        class NoMany:
            def __init__(self, p):
                self._p = p
                for at in _PLANT_ATTRS:
                    if at not in ("reset", "advance", "controller_info_data"):
                        setattr(self, at, getattr(p, at))

            def reset(self, sc):
                return self._p.reset(sc)

            def advance(self, *args):
                return self._p.advance(*args)

            def controller_info_data(self):
                return self._p.controller_info_data()

        d = simulate(NoMany(make()), None, SCENARIO)
        np.testing.assert_allclose(d["F_net"], a["F_net"], rtol=1e-9,
                                   atol=1e-9 * np.max(np.abs(a["F_net"])))


def _reference_plant():
    return _linear_plant()


def _jsonable_without_nan(d):
    text = json.dumps(d, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    assert "NaN" not in text and "Infinity" not in text, text[:300]


@pytest.mark.parametrize("package_name, name", _discover(controllers, _is_controller_class))
def test_controller_conformance(package_name, name):
    make = _factory(name, _load(package_name, name))
    controller = make()
    assert isinstance(controller, Controller)
    scenario = Scenario(duration_s=0.5, noise=20.0, seed=5)
    plant = _reference_plant()
    a = simulate(plant, controller, scenario)  # raises on bad shape / NaN / limit
    n_act = len(plant.input_names)
    assert a["command"].shape == (a.time.size, n_act)
    assert np.isfinite(a["command"]).all()
    assert np.max(np.abs(a["command"])) <= 6.0
    b = simulate(_reference_plant(), make(), scenario)
    np.testing.assert_array_equal(a["command"], b["command"])
    c = simulate(plant, controller, scenario)  # second reset of the same instance
    np.testing.assert_array_equal(a["command"], c["command"])
    assert isinstance(controller.diagnostics(), dict)
    # one step by hand, with the info the loop would build
    info = controller_info(plant, scenario, 2000.0)
    assert isinstance(info, ControllerInfo)
    controller.reset(info)
    u = controller.step(0.0, 0.0, 2 * math.pi * 20.0, np.zeros(len(plant.sensor_names)))
    u = np.asarray(u)
    assert u.shape == (n_act,) and np.isfinite(u).all()
    assert np.all(np.abs(u) <= info.torque_limit_nm)


@pytest.mark.parametrize("package_name, name", _discover(controllers, _is_controller_class))
def test_controller_diagnostics_are_finite(package_name, name):
    """diagnostics() scalars are JSON-able and never NaN/inf, also before the first
    estimate (report 0 or a flag instead)."""
    controller = _factory(name, _load(package_name, name))()
    r = simulate(_reference_plant(), controller, Scenario(duration_s=0.3, seed=2))
    _jsonable_without_nan(controller.diagnostics())
    bad = [k for k, v in r.diagnostics.items() if not np.isfinite(v).all()]
    assert not bad, f"{name}.diagnostics() gave non-finite values for {bad}"


def test_discovery_covers_the_planned_names():
    # a guard that discovery finds the plants and controllers among the public names
    found = {p.values[1] for p in _discover(plants, _is_plant_class)}
    assert {"ResonantEHA", "LinearPlant"} <= found
    found = {p.values[1] for p in _discover(controllers, _is_controller_class)}
    assert {"ManualSearch", "Passive", "FxLMS", "HHC", "QPAllocator"} <= found
