"""Bad input is refused before work starts, with a ValueError naming the field.

Two parts:

* an enumerated catalogue (:func:`catalogue`): every field of every parameter dataclass
  (acsr.params), Scenario, the speed schedules, Fault, ControllerInfo, each controller's
  options, ``simulate`` / ``controller_info`` / ``Result.save`` arguments, each with the
  bad values of its kind, grouped by category. ``python -m tests.test_bad_input`` prints
  the counts; ``test_catalogue_size`` pins them (>= 200 kinds).
* property-based tests (hypothesis) over the same targets: random bad values of each
  field's kind, random valid values round-tripping.

"Refused" means ``ValueError`` whose message contains the field's name (the check
``_refused``): an ``AttributeError``, ``TypeError`` or ``FloatingPointError`` is an
obscure error and fails the test, as does silent acceptance.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from typing import Any, Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acsr import Result, Scenario
from acsr import params as P
from acsr.protocols import ControllerInfo
from acsr.scenarios import ConstantSpeed, Fault, SpeedRamp, SpeedStep

# --------------------------------------------------------------------------------------
# the catalogue
# --------------------------------------------------------------------------------------
Case = tuple[str, str, str, Callable[[], Any]]  # category, label, expected text, thunk


def _presets() -> dict[str, Any]:
    eha = P.EHAParams.table_5_2()
    return {
        "LinearEHAParams": P.LinearEHAParams.table_4_1(),
        "MotorParams": eha.motor, "PumpParams": eha.pump, "CylinderParams": eha.cylinder,
        "HydraulicParams": eha.hydraulics, "PoppetValveParams": P.PoppetValveParams.table_4_2(),
        "RefeedingParams": eha.refeeding, "EHAParams": eha,
        "PiezoPumpParams": P.PiezoPumpParams.table_3_1(),
        "RotorcraftSize": P.appendix_sizes()[0],
    }


def _bad_values(check: str) -> list[tuple[str, Any]]:
    """(category, value) bad for a numeric field with ``check``."""
    out = [("None", None), ("boolean", True), ("string", "1.0"), ("non-finite", math.nan),
           ("non-finite", math.inf), ("wrong shape", [1.0])]
    if check == "positive":
        out += [("out of range", 0.0), ("out of range", -1.0)]
    elif check in ("nonnegative", "ratio"):
        out += [("out of range", -1e-3)]
    elif check == "unit_interval":
        out += [("out of range", 1.5), ("out of range", -0.1)]
    return out


def _param_cases() -> list[Case]:
    cases: list[Case] = []
    for cls_name, preset in _presets().items():
        for f in dataclasses.fields(preset):
            label = f"{cls_name}.{f.name}"
            if "check" in f.metadata:
                for cat, v in _bad_values(f.metadata["check"]):
                    cases.append((cat, f"{label}={v!r}", label,
                                  lambda p=preset, n=f.name, v=v: dataclasses.replace(p, **{n: v})))
            elif dataclasses.is_dataclass(getattr(preset, f.name)):
                for cat, v in (("None", None), ("wrong type", 5.0)):
                    if f.default is None and v is None:
                        continue  # optional sub-set
                    cases.append((cat, f"{label}={v!r}", label,
                                  lambda p=preset, n=f.name, v=v: dataclasses.replace(p, **{n: v})))
    size = _presets()["RotorcraftSize"]
    cases += [("None", "RotorcraftSize.name=None", "RotorcraftSize.name",
               lambda: dataclasses.replace(size, name=None)),
              ("wrong shape", "RotorcraftSize.pump_displacements=(1,)",
               "RotorcraftSize.pump_displacements",
               lambda: dataclasses.replace(size, pump_displacements=(1e-6,)))]
    return cases


_SCENARIO_FIELDS = {"frequency_hz": "positive", "amplitude_m": "nonnegative",
                    "duration_s": "positive", "offset_torque_nm": "finite",
                    "noise": "nonnegative", "force_amplitude_n": "nonnegative"}


def _scenario_cases() -> list[Case]:
    cases: list[Case] = []
    for name, check in _SCENARIO_FIELDS.items():
        for cat, v in _bad_values(check):
            cases.append((cat, f"Scenario.{name}={v!r}", f"Scenario.{name}",
                          lambda n=name, v=v: Scenario(**{n: v})))
    for cat, v in (("None", None), ("boolean", True), ("non-integer", 1.5),
                   ("out of range", -5), ("string", "3")):
        cases.append((cat, f"Scenario.seed={v!r}", "Scenario.seed",
                      lambda v=v: Scenario(seed=v)))
    for cat, v, text in (("non-integer", ((2.5, 0.1),), "order"),
                         ("boolean", ((True, 0.1),), "order"),
                         ("out of range", ((1, 0.1),), "order"),
                         ("out of range", ((3, -0.1),), "Harmonic.ratio"),
                         ("None", ((3, None),), "Harmonic.ratio"),
                         ("wrong type", "2,0.1", "Scenario.harmonics"),
                         ("wrong type", ((3,),), "Scenario.harmonics"),
                         ("out of range", ((3, 0.1), (3, 0.2)), "repeated")):
        cases.append((cat, f"Scenario.harmonics={v!r}", text,
                      lambda v=v: Scenario(harmonics=v)))
    cases += [("wrong type", "Scenario.rotor_speed=1.0", "Scenario.rotor_speed",
               lambda: Scenario(rotor_speed=1.0)),
              ("wrong type", "Scenario.faults='x'", "Scenario.faults",
               lambda: Scenario(faults="sensor_nan")),
              ("wrong type", "Scenario.faults=[3]", "Scenario.faults",
               lambda: Scenario(faults=[3])),
              ("unknown key", "Scenario.faults=[{'kind':..., 'when': 1}]", "when",
               lambda: Scenario(faults=[{"kind": "sensor_nan", "time_s": 0.1, "when": 1}])),
              ("unknown key", "Scenario.from_dict({'frequency': 20})", "frequency",
               lambda: Scenario.from_dict({"frequency": 20.0})),
              ("wrong type", "Scenario.from_dict('20 Hz')", "Scenario.from_dict",
               lambda: Scenario.from_dict("20 Hz")),
              ("unknown key", "Scenario.from_dict(rotor_speed kind)", "rotor_speed",
               lambda: Scenario.from_dict({"rotor_speed": {"kind": "warp"}})),
              ("unknown key", "Scenario.from_dict(rotor_speed field)", "rotor_speed",
               lambda: Scenario.from_dict({"rotor_speed": {"kind": "step", "size": 1}})),
              ("wrong type", "Scenario.from_toml(garbage)", "Scenario TOML",
               lambda: Scenario.from_toml("frequency_hz = = 2")),
              ("out of range", "Scenario.duration_s shorter than a sample", "duration_s",
               lambda: Scenario(duration_s=1e-6).n_samples(2000.0))]
    for cls, name, check in ((ConstantSpeed, "ratio_value", "positive"),
                             (SpeedRamp, "change", "finite"), (SpeedRamp, "start_s", "nonnegative"),
                             (SpeedRamp, "duration_s", "positive"),
                             (SpeedStep, "change", "finite"), (SpeedStep, "time_s", "nonnegative")):
        for cat, v in _bad_values(check):
            cases.append((cat, f"{cls.__name__}.{name}={v!r}", f"{cls.__name__}.{name}",
                          lambda c=cls, n=name, v=v: c(**{n: v})))
    cases += [("out of range", "SpeedRamp.change=-1.2", "SpeedRamp.change",
               lambda: SpeedRamp(change=-1.2)),
              ("out of range", "SpeedStep.change=-1", "SpeedStep.change",
               lambda: SpeedStep(change=-1.0))]
    return cases


def _fault_cases() -> list[Case]:
    cases: list[Case] = []
    for cat, v in (("None", None), ("wrong type", 3), ("unknown key", "motor_fire")):
        cases.append((cat, f"Fault.kind={v!r}", "Fault.kind", lambda v=v: Fault(v, 0.1)))
    for cat, v in _bad_values("nonnegative"):
        cases.append((cat, f"Fault.time_s={v!r}", "Fault.time_s",
                      lambda v=v: Fault("sensor_nan", v)))
    for cat, v in (("boolean", True), ("non-integer", 1.5), ("out of range", -1),
                   ("string", "0")):
        cases.append((cat, f"Fault.channel={v!r}", "Fault.channel",
                      lambda v=v: Fault("sensor_nan", 0.1, None, v)))
    cases += [("ignored input", "Fault(tach_loss, channel=0)", "Fault.channel",
               lambda: Fault("tach_loss", 0.1, None, 0))]
    for cat, v in (("out of range", 0.1), ("out of range", 0.05), ("boolean", True),
                   ("non-finite", math.nan), ("string", "1")):
        cases.append((cat, f"Fault.end_s={v!r}", "Fault.end_s",
                      lambda v=v: Fault("sensor_nan", 0.1, None, None, v)))
    # value: required, ignored, or out of range per kind
    for kind in ("sensor_nan", "sensor_stuck", "sensor_polarity", "tach_loss", "tach_zero_speed",
                 "actuator_dead", "actuator_free", "actuator_stuck", "actuator_polarity"):
        cases.append(("ignored input", f"Fault({kind}, value=1)", "takes no value",
                      lambda k=kind: Fault(k, 0.1, 1.0)))
    for kind in ("sensor_spikes", "sensor_saturation", "sensor_latency", "tach_phase_slip",
                 "tach_implausible_speed", "actuator_bias"):
        cases.append(("None", f"Fault({kind}) without value", "required",
                      lambda k=kind: Fault(k, 0.1)))
    for kind, v in (("sensor_saturation", -1.0), ("sensor_saturation", 0.0),
                    ("sensor_latency", -1e-3), ("tach_implausible_speed", 0.0),
                    ("sensor_spikes", -5.0)):
        cases.append(("out of range", f"Fault({kind}, {v})", "Fault.value",
                      lambda k=kind, v=v: Fault(k, 0.1, v)))
    for kind in ("sensor_gain", "actuator_gain", "sensor_bias", "actuator_bias"):
        for cat, v in (("non-finite", math.nan), ("boolean", True), ("string", "2")):
            cases.append((cat, f"Fault({kind}, {v!r})", "Fault.value",
                          lambda k=kind, v=v: Fault(k, 0.1, v)))
    return cases


def _info_cases() -> list[Case]:
    cases: list[Case] = []
    for name, check in (("sample_rate_hz", "positive"), ("torque_limit_nm", "positive"),
                        ("rms_torque_limit_nm", "positive"), ("offset_torque_nm", "finite"),
                        ("nominal_frequency_hz", "positive")):
        for cat, v in _bad_values(check):
            cases.append((cat, f"ControllerInfo.{name}={v!r}", f"ControllerInfo.{name}",
                          lambda n=name, v=v: ControllerInfo(**{"sample_rate_hz": 2000.0,
                                                                n: v})))
    for name in ("n_actuators", "n_sensors"):
        for cat, v in (("None", None), ("boolean", True), ("non-integer", 1.5),
                       ("out of range", 0), ("string", "1")):
            cases.append((cat, f"ControllerInfo.{name}={v!r}", f"ControllerInfo.{name}",
                          lambda n=name, v=v: ControllerInfo(2000.0, **{n: v})))
    for cat, v in (("wrong shape", ()), ("non-integer", (1, 2.5)), ("boolean", (True,)),
                   ("out of range", (0, 1)), ("None", None), ("string", "12"),
                   ("out of range", (1, 1)), ("Nyquist", (1, 60))):
        cases.append((cat, f"ControllerInfo.harmonics={v!r}", "ControllerInfo.harmonics",
                      lambda v=v: ControllerInfo(2000.0, harmonics=v)))
    cases += [
        ("out of range", "ControllerInfo rms > peak", "rms_torque_limit_nm",
         lambda: ControllerInfo(2000.0, torque_limit_nm=2.0, rms_torque_limit_nm=3.0)),
        ("out of range", "ControllerInfo offset beyond peak", "offset_torque_nm",
         lambda: ControllerInfo(2000.0, offset_torque_nm=-7.0)),
        ("wrong type", "ControllerInfo.secondary_path=3", "ControllerInfo.secondary_path",
         lambda: ControllerInfo(2000.0, secondary_path=3.0)),
        ("wrong type", "ControllerInfo.plant_data=[]", "ControllerInfo.plant_data",
         lambda: ControllerInfo(2000.0, plant_data=[1])),
        ("out of range", "ControllerInfo.seed=-1", "ControllerInfo.seed",
         lambda: ControllerInfo(2000.0, seed=-1)),
        ("boolean", "ControllerInfo.seed=True", "ControllerInfo.seed",
         lambda: ControllerInfo(2000.0, seed=True)),
    ]
    return cases


_FLOAT_OPTIONS = {
    "FxLMS": {"step_size": "positive", "leakage": "nonnegative", "offset_margin_nm": "nonnegative",
              "start_revolutions": "nonnegative", "watchdog_ratio": "positive"},
    "HHC": {"relaxation": "positive", "effort_weight": "nonnegative",
            "offset_margin_nm": "nonnegative", "start_revolutions": "nonnegative"},
    "QPAllocator": {"shaft_margin_nm": "nonnegative", "change_limit_nm": "positive",
                    "mean_change_limit_nm": "nonnegative"},
    "SecondaryPath": {"probe_nm": "nonnegative", "forgetting": "positive",
                      "process_noise": "nonnegative", "disturbance_noise": "nonnegative",
                      "gain_factor": "positive", "phase_offset_deg": "finite"},
    "Supervisor": {"probe_nm": "positive", "measurement_limit": "positive",
                   "accept_level_revolutions": "positive", "phase_jump_deg": "positive",
                   "decay_revolutions": "positive", "max_bad_fraction": "unit_interval",
                   "converged_ratio": "unit_interval", "match_phase_deg": "positive",
                   "match_gain": "positive", "trial_ratio": "unit_interval"},
    "TMatrixIdentifier": {"forgetting": "positive", "prior_weight": "positive",
                          "outlier_ratio": "positive", "cond_factor": "positive",
                          "gain_bound": "positive", "probe_nm": "nonnegative",
                          "validation_memory": "positive"},
}
#: options whose None is a documented value: a fraction of the plant's peak torque, set at
#: reset (controllers.hhc / qp: offset_margin_nm, shaft_margin_nm, change limits)
_NONE_ALLOWED = {("FxLMS", "offset_margin_nm"), ("HHC", "offset_margin_nm"),
                 ("QPAllocator", "shaft_margin_nm"), ("QPAllocator", "change_limit_nm"),
                 ("QPAllocator", "mean_change_limit_nm")}
_INT_OPTIONS = {"FxLMS": ("watchdog_patience", "identify_revolutions"),
                "HHC": ("update_revolutions", "watchdog_patience"),
                "QPAllocator": ("update_revolutions",),
                "Supervisor": ("recover_revolutions", "settle_revolutions",
                               "measure_revolutions", "max_reengagements",
                               "max_candidates", "trial_revolutions", "max_trials"),
                "TMatrixIdentifier": ("min_observations", "probe_updates", "warmup_updates")}
_CHOICE_OPTIONS = {"FxLMS": {"error": ("nope", None, 1), "offset": ("nope", None)},
                   "HHC": {"offset": ("nope", 0), "t_identification": ("nope", 1, True),
                           "command_model": ("nope", 1, True)},
                   "QPAllocator": {"solver": ("NOPE", None, 3), "shaft_model": ("nope", None),
                                   "backend": ("nope", None, 1),
                                   "t_identification": ("lms", 2.0)},
                   "SecondaryPath": {"identify": ("lms", True)},
                   "Supervisor": {"least_unloaded": ("nope", None, True)}}
_BOOL_OPTIONS = {"QPAllocator": ("non_reversing",), "SecondaryPath": ("track_speed",),
                 "Supervisor": ("reengage", "recheck"),
                 "TMatrixIdentifier": ("mean_regressor",)}


def _controller_cls(name: str) -> Any:
    import controllers as C

    return getattr(C, name)


def _controller_cases() -> list[Case]:
    cases: list[Case] = []
    for cls_name, opts in _FLOAT_OPTIONS.items():
        for opt, check in opts.items():
            for cat, v in _bad_values(check):
                if cat == "wrong shape" and cls_name == "SecondaryPath":
                    continue
                if v is None and (cls_name, opt) in _NONE_ALLOWED:
                    continue
                cases.append((cat, f"{cls_name}({opt}={v!r})", f"{cls_name}.{opt}",
                              lambda c=cls_name, o=opt, v=v: _controller_cls(c)(**{o: v})))
    for cls_name, opts in _INT_OPTIONS.items():
        for opt in opts:
            for cat, v in (("None", None), ("boolean", True), ("non-integer", 2.5),
                           ("string", "2"), ("out of range", -1)):
                cases.append((cat, f"{cls_name}({opt}={v!r})", f"{cls_name}.{opt}",
                              lambda c=cls_name, o=opt, v=v: _controller_cls(c)(**{o: v})))
    for cls_name, opts in _CHOICE_OPTIONS.items():
        for opt, values in opts.items():
            for v in values:
                cat = "None" if v is None else ("boolean" if isinstance(v, bool) else
                                                "unknown key" if isinstance(v, str) else
                                                "wrong type")
                cases.append((cat, f"{cls_name}({opt}={v!r})", f"{cls_name}.{opt}",
                              lambda c=cls_name, o=opt, v=v: _controller_cls(c)(**{o: v})))
    for cls_name, opts in _BOOL_OPTIONS.items():
        for opt in opts:
            for v in (None, 1, "yes"):
                cases.append(("wrong type", f"{cls_name}({opt}={v!r})", f"{cls_name}.{opt}",
                              lambda c=cls_name, o=opt, v=v: _controller_cls(c)(**{o: v})))
    for cat, v in (("out of range", [0]), ("out of range", [0.0, 0.0]),
                   ("out of range", [-1.0]), ("non-finite", [math.nan]), ("wrong shape", [[1.0]]),
                   ("wrong shape", []), ("boolean", [True]), ("string", "1"),
                   ("None", [None])):
        cases.append((cat, f"HHC(sensor_weights={v!r})", "HHC.sensor_weights",
                      lambda v=v: _controller_cls("HHC")(sensor_weights=v)))
    cases += [("out of range", "HHC(relaxation=2)", "HHC.relaxation",
               lambda: _controller_cls("HHC")(relaxation=2.0)),
              ("out of range", "SecondaryPath(forgetting=1.1)", "SecondaryPath.forgetting",
               lambda: _controller_cls("SecondaryPath")(forgetting=1.1)),
              ("wrong shape", "SecondaryPath(source=[[nan]])", "SecondaryPath.source",
               lambda: _controller_cls("SecondaryPath")(np.array([[math.nan]]))),
              ("out of range", "Supervisor(measurement_limit=1)", "Supervisor.measurement_limit",
               lambda: _controller_cls("Supervisor")(measurement_limit=1.0)),
              ("out of range", "Supervisor(match_phase_deg=90)", "Supervisor.match_phase_deg",
               lambda: _controller_cls("Supervisor")(match_phase_deg=90.0)),
              ("out of range", "Supervisor(match_gain=1)", "Supervisor.match_gain",
               lambda: _controller_cls("Supervisor")(match_gain=1.0)),
              ("wrong shape", "Supervisor(speed_range=(0.5,))", "Supervisor.speed_range",
               lambda: _controller_cls("Supervisor")(speed_range=(0.5,))),
              ("out of range", "Supervisor(speed_range=(1.2, 2))", "Supervisor.speed_range",
               lambda: _controller_cls("Supervisor")(speed_range=(1.2, 2.0))),
              ("wrong type", "FxLMS(estimator=3)", "FxLMS.estimator",
               lambda: _controller_cls("FxLMS")(estimator=3))]
    return cases


def _loop_cases() -> list[Case]:
    from acsr import simulate
    from acsr.loop import controller_info, run_open_loop
    from tests._toy import ConstantController, ToyPlant

    s = Scenario(duration_s=0.01)
    c = ConstantController(-1.0)
    cases: list[Case] = [
        ("wrong type", "simulate(scenario='20 Hz')", "scenario",
         lambda: simulate(ToyPlant(), c, "20 Hz")),
        ("wrong type", "simulate(scenario=dict)", "scenario",
         lambda: simulate(ToyPlant(), c, {"frequency_hz": 20.0})),
        ("wrong type", "simulate(controller=object())", "lacks",
         lambda: simulate(ToyPlant(), object(), s)),
        ("wrong type", "simulate(plant=object())", "lacks",
         lambda: simulate(object(), c, s)),
        ("Nyquist", "simulate(harmonics=(1, 60)) at 2 kHz", "Nyquist",
         lambda: simulate(ToyPlant(), c, s, harmonics=(1, 60))),
        ("Nyquist", "input harmonic above Nyquist", "Nyquist",
         lambda: simulate(ToyPlant(), c, Scenario(duration_s=0.01, harmonics=((60, 0.01),)))),
        ("Nyquist", "speed ramp pushes h5 over Nyquist", "Nyquist",
         lambda: simulate(ToyPlant(), c, Scenario(frequency_hz=180.0, duration_s=0.05,
                                                   harmonics=(),
                                                   rotor_speed=SpeedRamp(0.2, 0.0, 0.04)),
                          harmonics=(1, 5))),
        ("non-integer", "simulate(harmonics=(1.5,))", "harmonics",
         lambda: simulate(ToyPlant(), c, s, harmonics=(1.5,))),
        ("boolean", "simulate(harmonics=(True,))", "harmonics",
         lambda: simulate(ToyPlant(), c, s, harmonics=(True,))),
        ("wrong shape", "simulate(harmonics=())", "harmonics",
         lambda: simulate(ToyPlant(), c, s, harmonics=())),
        ("string", "simulate(harmonics='12')", "harmonics",
         lambda: simulate(ToyPlant(), c, s, harmonics="12")),
        ("out of range", "simulate(harmonics=(0,))", "harmonics",
         lambda: simulate(ToyPlant(), c, s, harmonics=(0,))),
        ("beyond motor limits", "simulate(torque_limit_nm=8) > 6 N m motor", "torque_limit_nm",
         lambda: simulate(ToyPlant(), c, s, torque_limit_nm=8.0)),
        ("beyond motor limits", "simulate(rms_torque_limit_nm=3) > 2.1", "rms_torque_limit_nm",
         lambda: simulate(ToyPlant(), c, s, rms_torque_limit_nm=3.0)),
        ("boolean", "simulate(torque_limit_nm=True)", "torque_limit_nm",
         lambda: simulate(ToyPlant(), c, s, torque_limit_nm=True)),
        ("out of range", "simulate(sample_rate_hz=-1)", "sample_rate_hz",
         lambda: simulate(ToyPlant(), c, s, sample_rate_hz=-1.0)),
        ("None", "simulate(sample_rate_hz=None)", "sample_rate_hz",
         lambda: simulate(ToyPlant(), c, s, sample_rate_hz=None)),
        ("unknown key", "simulate(record=['nope'])", "record",
         lambda: simulate(ToyPlant(), c, s, record=["nope"])),
        ("wrong type", "simulate(record=3)", "record",
         lambda: simulate(ToyPlant(), c, s, record=3)),
        ("boolean", "simulate(diagnostics_every=True)", "diagnostics_every",
         lambda: simulate(ToyPlant(), c, s, diagnostics_every=True)),
        ("non-integer", "simulate(diagnostics_every=2.5)", "diagnostics_every",
         lambda: simulate(ToyPlant(), c, s, diagnostics_every=2.5)),
        ("unknown key", "simulate(on_error='ignore')", "on_error",
         lambda: simulate(ToyPlant(), c, s, on_error="ignore")),
        ("wrong type", "simulate(progress='yes')", "progress",
         lambda: simulate(ToyPlant(), c, s, progress="yes")),
        ("ignored input", "force_amplitude_n to a displacement-driven plant",
         "force_amplitude_n", lambda: simulate(ToyPlant(), c, Scenario(duration_s=0.01,
                                                                       force_amplitude_n=100.0))),
        ("ignored input", "force_amplitude_n, passive run", "force_amplitude_n",
         lambda: simulate(ToyPlant(), None, Scenario(duration_s=0.01, force_amplitude_n=1.0))),
        ("out of range", "Fault channel beyond the plant's sensors", "channel",
         lambda: simulate(ToyPlant(), c, Scenario(duration_s=0.01,
                                                  faults=[Fault("sensor_nan", 0.0, None, 3)]))),
        ("out of range", "Fault channel beyond the plant's actuators", "channel",
         lambda: simulate(ToyPlant(), c, Scenario(duration_s=0.01,
                                                  faults=[Fault("actuator_dead", 0.0, None, 1)]))),
        ("out of range", "offset beyond the limit", "offset_torque_nm",
         lambda: simulate(ToyPlant(), c, Scenario(duration_s=0.01, offset_torque_nm=-7.0))),
        ("wrong type", "controller_info(scenario='x')", "scenario",
         lambda: controller_info(ToyPlant(), "x", 2000.0)),
        ("wrong shape", "run_open_loop(commands wrong length)", "shape",
         lambda: run_open_loop(ToyPlant(), s, np.zeros(7))),
        ("non-finite", "run_open_loop(commands NaN)", "non-finite",
         lambda: run_open_loop(ToyPlant(), s, np.full(20, math.nan))),
        ("wrong type", "run_open_loop(commands='a')", "commands",
         lambda: run_open_loop(ToyPlant(), s, "a")),
    ]
    r = Result(np.arange(3.0), {"x": np.zeros(3)})
    cases += [
        ("unknown key", "Result.save('x.json')", "x.json", lambda: r.save("/tmp/x.json")),
        ("wrong type", "Result.save(object array)", "dtype",
         lambda: Result(np.arange(2.0), {"o": np.array([None, 1], dtype=object)}).save(
             "/tmp/reliability_obj.npz")),
        ("wrong shape", "Result signal of the wrong length", "shape",
         lambda: Result(np.arange(3.0), {"x": np.zeros(4)})),
        ("wrong type", "save_toml(not a parameter set)", "save_toml",
         lambda: P.save_toml({"a": 1}, "/tmp/reliability_x.toml")),
    ]
    return cases


def catalogue() -> list[Case]:
    """Every bad-input case the tests try."""
    return (_param_cases() + _scenario_cases() + _fault_cases() + _info_cases()
            + _controller_cases() + _loop_cases())


def counts() -> Counter:
    """Number of bad-input kinds per category."""
    return Counter(cat for cat, *_ in catalogue())


CASES = catalogue()


def _refused(thunk: Callable[[], Any], expect: str) -> None:
    with pytest.raises(ValueError) as err:
        thunk()
    assert expect.lower() in str(err.value).lower(), str(err.value)


@pytest.mark.parametrize("case", CASES, ids=[label for _, label, _, _ in CASES])
def test_refused_with_the_field_named(case):
    _, _, expect, thunk = case
    _refused(thunk, expect)


def test_catalogue_size():
    c = counts()
    assert sum(c.values()) >= 200
    for cat in ("None", "boolean", "string", "non-finite", "wrong shape", "out of range",
                "non-integer", "Nyquist", "beyond motor limits", "ignored input",
                "unknown key", "wrong type"):
        assert c[cat] > 0, cat


# --------------------------------------------------------------------------------------
# property-based
# --------------------------------------------------------------------------------------
_PRESETS = _presets()
_NUMERIC = [(cls, f.name, f.metadata["check"]) for cls, p in _PRESETS.items()
            for f in dataclasses.fields(p) if "check" in f.metadata]


def _bad_strategy(check: str) -> st.SearchStrategy:
    common = st.one_of(st.none(), st.booleans(), st.text(max_size=3),
                       st.sampled_from([math.nan, math.inf, -math.inf]),
                       st.lists(st.floats(allow_nan=False), min_size=1, max_size=2))
    if check == "positive":
        return st.one_of(common, st.floats(max_value=0.0, allow_nan=False,
                                           allow_infinity=False))
    if check in ("nonnegative", "ratio"):
        return st.one_of(common, st.floats(max_value=-1e-300, allow_nan=False,
                                           allow_infinity=False))
    if check == "unit_interval":
        return st.one_of(common, st.floats(min_value=1.0 + 1e-9, allow_infinity=False),
                         st.floats(max_value=-1e-300, allow_infinity=False))
    return common


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_params_refuse_bad_values(data):
    cls, name, check = data.draw(st.sampled_from(_NUMERIC))
    v = data.draw(_bad_strategy(check))
    _refused(lambda: dataclasses.replace(_PRESETS[cls], **{name: v}), f"{cls}.{name}")


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_params_accept_and_round_trip_good_values(data):
    cls, name, check = data.draw(st.sampled_from(_NUMERIC))
    lo = {"positive": 1e-9, "nonnegative": 0.0, "ratio": 0.0, "unit_interval": 0.0,
          "finite": -1e6}[check]
    hi = 1.0 if check == "unit_interval" else 1e6
    v = data.draw(st.floats(min_value=lo, max_value=hi))
    try:
        p = dataclasses.replace(_PRESETS[cls], **{name: v})
    except ValueError as exc:  # a cross-field rule (e.g. vapour < system pressure)
        assert "must be below" in str(exc) or "must" in str(exc)
        return
    assert getattr(p, name) == v
    assert type(p).from_dict(p.to_dict()) == p


@settings(max_examples=80, deadline=None)
@given(st.data())
def test_scenario_refuses_bad_values(data):
    name, check = data.draw(st.sampled_from(sorted(_SCENARIO_FIELDS.items())))
    v = data.draw(_bad_strategy(check))
    _refused(lambda: Scenario(**{name: v}), f"Scenario.{name}")


_FAULT_VALUE_KINDS = ("sensor_gain", "sensor_bias", "sensor_dropout", "sensor_spikes",
                      "sensor_saturation", "sensor_latency", "tach_phase_slip",
                      "tach_implausible_speed", "actuator_gain", "actuator_bias")


@settings(max_examples=80, deadline=None)
@given(kind=st.sampled_from(_FAULT_VALUE_KINDS),
       start=st.floats(0.0, 5.0), length=st.floats(1e-3, 5.0),
       value=st.floats(1e-3, 10.0), channel=st.one_of(st.none(), st.integers(0, 3)))
def test_faults_round_trip_through_scenario_dict_and_toml(kind, start, length, value, channel):
    if kind.startswith("tach"):
        channel = None
    f = Fault(kind, start, value, channel, start + length)
    s = Scenario(faults=(f,), duration_s=1.0)
    assert Scenario.from_dict(s.to_dict()) == s
    back = Scenario.from_toml(s.to_toml())
    assert back.faults[0].kind == kind and back.faults[0].channel == channel
    assert back.faults[0].end_s == pytest.approx(start + length, rel=1e-15)


@settings(max_examples=60, deadline=None)
@given(field=st.sampled_from(["sample_rate_hz", "torque_limit_nm", "rms_torque_limit_nm",
                              "nominal_frequency_hz"]), data=st.data())
def test_controller_info_refuses_bad_values(field, data):
    v = data.draw(_bad_strategy("positive"))
    _refused(lambda: ControllerInfo(**{"sample_rate_hz": 2000.0, field: v}),
             f"ControllerInfo.{field}")


_OPTION_CASES = [(c, o, chk) for c, opts in _FLOAT_OPTIONS.items() for o, chk in opts.items()]


@settings(max_examples=80, deadline=None)
@given(st.data())
def test_controller_options_refuse_bad_values(data):
    cls_name, opt, check = data.draw(st.sampled_from(_OPTION_CASES))
    v = data.draw(_bad_strategy(check))
    if cls_name == "SecondaryPath" and isinstance(v, list):
        v = None
    if v is None and (cls_name, opt) in _NONE_ALLOWED:
        v = math.nan
    _refused(lambda: _controller_cls(cls_name)(**{opt: v}), f"{cls_name}.{opt}")


@settings(max_examples=40, deadline=None)
@given(st.data())
def test_controller_integer_options_refuse_non_integers(data):
    cls_name, opt = data.draw(st.sampled_from([(c, o) for c, os in _INT_OPTIONS.items()
                                               for o in os]))
    v = data.draw(st.one_of(st.booleans(), st.none(), st.floats(0.01, 9.99).filter(
        lambda x: x != int(x)), st.text(max_size=2)))
    _refused(lambda: _controller_cls(cls_name)(**{opt: v}), f"{cls_name}.{opt}")


if __name__ == "__main__":  # python -m tests.test_bad_input: the counts by category
    c = counts()
    for cat, n in sorted(c.items(), key=lambda kv: -kv[1]):
        print(f"{cat:22s} {n}")
    print(f"{'total':22s} {sum(c.values())}")
