"""Declarative closed-loop sweeps: a TOML spec -> runs -> an xarray Dataset (netCDF + CSV).

``acsr sweep SPEC.toml --out DIR`` and :func:`run` evaluate every combination of the
spec's grid axes and Monte Carlo samples with :func:`acsr.study.evaluate`, the controller
designed on the nominal plant (the preset) while the simulated plant carries the
sampled parameters (``model_plant``). The runs go through
:func:`acsr.parallel.parallel_map`: local processes by default (joblib), or a
dask.distributed cluster (``cluster="local"`` for a ``LocalCluster``, ``scheduler=ADDRESS``
for a running one) with the same spec and results.

Spec (TOML; quantities as numbers in the field's unit -- SI, but degrees for the
``*_deg`` fields -- or strings with a unit, ``"500 MPa"``, ``"45 deg"``; a power-of-ten
unit is scaled in decimal, so ``"0.18 mm"`` is exactly ``0.18e-3``, :func:`parse_quantity`)::

    [sweep]
    name = "robustness_mc"      # results are DIR/<files>; the name labels them
    seed = 3                    # every sampled value and noise seed derives from it
    samples = 64                # Monte Carlo samples (the ``sample`` dimension; default 1)
    metrics = ["fundamental_attenuation_db", ...]   # kept (default: DEFAULT_METRICS)
    n_harmonics = 5             # orders in the metrics
    [sweep.targets]             # "fraction of runs meeting a target" (default below)
    fundamental_attenuation_db = ">= 20"
    [plant]
    preset = "proof_of_concept" # a ResonantEHA constructor (PLANT_PRESETS)
    params = "file.toml"        # optional: EHAParams saved with acsr.params.save_toml
    options = { free_play = true }   # ResonantEHA constructor options
    [parameters.bulk_modulus]   # a sampled parameter (field of EHAParams, found by name
    distribution = "uniform"    #   or as a dotted path "hydraulics.bulk_modulus")
    low = "500 MPa"             # uniform / log-uniform: low, high; normal: mean, std
    high = "900 MPa"
    [parameters.friction]       # one factor applied to several fields
    fields = ["cylinder.friction_force", "pump.coulomb_friction_pos", ...]
    relative = true             # values multiply the nominal ("+-50 %" = 0.5 .. 1.5)
    distribution = "uniform"
    low = 0.5
    high = 1.5
    [parameters.free_play_angle]
    values = ["10 deg", "20 deg"]   # a grid: its own dimension
    [scenario]                  # acsr.Scenario fields; a list is a grid axis, a table
    frequency_hz = [15.0, 20.0] #   with ``distribution`` is sampled
    duration_s = 1.5
    amplitude_m = "0.18 mm"
    noise = 0.0
    rotor_speed = { kind = "ramp", change = -0.1, start_s = 0.5, duration_s = 1.0 }
    phase_error_deg = { distribution = "uniform", low = -45.0, high = 45.0 }  # degrees
    gain_error = 1.0            # secondary-path estimate errors (SecondaryPath
                                #   phase_offset_deg, gain_factor) of every controller
    [controllers]
    names = ["fxlms", "hhc", "qp"]
    [controllers.fxlms]         # constructor options of one controller
    step_size = 0.25

Checks (:func:`load_spec`, before any run; :class:`SweepSpecError` naming the field, the
value and its unit; ``acsr sweep`` prints it on one line and exits 2): every grid value and
every distribution bound (a normal distribution's mean) valid for its field; every
scenario the scenario axes combine into valid, below Nyquist at the runs' 2 kHz, with a
record of at most 1 GiB and spanning the metrics' last 10 revolutions; controller options
the constructor takes; no repeated grid value; ``samples > 1`` only with something
sampled or noise (:func:`_check_buildable` lists what is left to the runs).

Dimensions: ``controller``, then the parameter grids, then the scenario grids (spec order),
then ``sample``; sampled values are coordinates along ``sample`` (the same draws for every
grid point and controller: paired comparisons). Each scenario's noise seed is
``seed + sample``.

Execution: runs that share a drive (scenario but for its seed), at least
``_BATCH_MIN_RUNS`` of them, go to the workers in tasks of up to ``_BATCH_RUNS``
(:func:`run_batch`: their passive references in one lane-kernel batch and their closed
loops advanced together, :func:`acsr.study.evaluate_many`, with the results of
:func:`run_one` bit for bit); every other run is a task of its own (:func:`run_one`).

Persistence: every finished run is written at once to ``DIR/runs/NNNNNN.json``
(atomically, :func:`acsr._io.atomic_path`); a restarted sweep reads them and runs only
the missing ones, so a killed sweep loses at most the runs in flight (the runs of a
batched task finish together). ``DIR/spec.json``
records the spec: a restart with a different spec in the same folder is refused. A run
that raises records ``failed`` and its ``error`` and the sweep goes on. At the end:
``DIR/<name>.nc`` (netCDF4), ``DIR/<name>.csv`` (one row per run), ``DIR/summary.json``
(statistics per controller and metric with the runs that never converged counted as inf,
:data:`STATISTICS_NOTE`) and the figures (metric distributions per controller, with the
share of non-converged runs, fraction meeting the targets, sensitivity ranking of the
sampled parameters).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import time
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace
from decimal import Decimal
from pathlib import Path
from typing import Any

import numpy as np

from acsr.study import LANE_MIN_RUNS

__all__ = [
    "DEFAULT_METRICS",
    "PLANT_PRESETS",
    "Distribution",
    "SweepResult",
    "SweepSpec",
    "load_dataset",
    "load_spec",
    "parse_quantity",
    "run",
]

#: Metrics kept when the spec does not list them (acsr.study.METRICS names).
DEFAULT_METRICS = (
    "fundamental_attenuation_db", "attenuation_db_h1", "attenuation_db_h2",
    "attenuation_db_h3", "rms_ratio_vs_passive", "rms_ratio_vs_baseline", "peak_torque_nm",
    "rms_torque_nm", "mean_electrical_power_w", "torque_reversals",
    "convergence_revolutions", "convergence_revolutions_30db", "fallback",
)
#: Target of the "fraction meeting the target" figure when the spec gives none: 20 dB
#: of fundamental attenuation against the passive EHA (assumed; the thesis's best manual
#: setting gave 12 dB against the baseline strut, Table 6.2).
DEFAULT_TARGETS = {"fundamental_attenuation_db": ">= 20"}
#: ResonantEHA constructors a spec may name.
PLANT_PRESETS = ("proof_of_concept", "table_4_2")
_DISTRIBUTIONS = ("uniform", "normal", "log-uniform")
_CONTROLLER_SCENARIO = ("phase_error_deg", "gain_error")

# unit -> (SI unit, factor); "deg" and the thesis's units through acsr.units
_UNITS: dict[str, tuple[str, float]] = {}
# unit -> its factor as an exact decimal, for the units whose factor is a power of ten:
# the number is scaled in decimal and rounded to float once ("0.18 mm" -> 0.18e-3
# exactly, where 0.18 * 1e-3 gives 0.00017999999999999998). The others (deg, cm^3/rev:
# factors with pi) multiply in float as before.
_EXACT: dict[str, Decimal] = {}


def _init_units() -> None:
    from acsr import units as u

    table = {
        "Pa": ("Pa", 1.0), "kPa": ("Pa", 1e3), "MPa": ("Pa", u.mpa(1.0)), "GPa": ("Pa", 1e9),
        "bar": ("Pa", u.bar(1.0)),
        "rad": ("rad", 1.0), "deg": ("rad", u.deg(1.0)),
        "m": ("m", 1.0), "mm": ("m", u.mm(1.0)), "um": ("m", 1e-6),
        "m^2": ("m^2", 1.0), "mm^2": ("m^2", u.mm2(1.0)),
        "m^3": ("m^3", 1.0), "cm^3": ("m^3", u.cm3(1.0)),
        "N": ("N", 1.0), "kN": ("N", 1e3),
        "N m": ("N m", 1.0), "Nm": ("N m", 1.0), "mNm": ("N m", u.mnm(1.0)),
        "N/m": ("N/m", 1.0), "kN/mm": ("N/m", u.kn_per_mm(1.0)),
        "N m/rad": ("N m/rad", 1.0),
        "kg m^2": ("kg m^2", 1.0), "kg cm^2": ("kg m^2", u.kg_cm2(1.0)),
        "cm^3/rev": ("m^3/rad", u.cm3_per_rev(1.0)), "m^3/rad": ("m^3/rad", 1.0),
        "m^3/(s Pa)": ("m^3/(s Pa)", 1.0),
        "Hz": ("Hz", 1.0), "s": ("s", 1.0), "ms": ("s", 1e-3),
        "N s/m": ("N s/m", 1.0), "N m s/rad": ("N m s/rad", 1.0),
        "-": ("-", 1.0),
    }
    exact = {}
    for unit, (_, factor) in table.items():
        dec = Decimal(repr(factor))
        # a factor that is a power of ten (1e-3, 1e6, ...): its shortest repr is exact
        if dec.normalize().as_tuple().digits == (1,):
            exact[unit] = dec
    _EXACT.update(exact)
    _UNITS.update(table)


_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def parse_quantity(value: Any, unit: str | None, name: str) -> float:
    """A spec quantity in the field's unit: a number (already in it) or
    ``"<number> <unit>"``.

    The field's unit is SI (``"Pa"``, ``"rad"``, ...) except for the scenario's
    ``*_deg`` fields, which are in degrees (``unit="deg"``): there ``"45 deg"`` is 45.0
    and ``"1 rad"`` 57.2958 (degrees), while a ``"rad"`` field takes ``"45 deg"`` as
    0.785398 rad. A unit whose factor is a power of ten is applied in decimal and rounded
    once (``"0.18 mm"`` is exactly ``0.18e-3``: a grid coordinate selects with the float
    literal); ``deg`` and ``cm^3/rev`` (factors with pi) multiply in float.

    Parameters
    ----------
    value : float or str
        ``500e6`` or ``"500 MPa"``; ``"50 %"`` is 0.5 (a fraction).
    unit : str or None
        The unit the field expects (``"Pa"``, ``"deg"``); None: no check (SI).
    name : str
        Spec field, for the error message.

    Raises
    ------
    ValueError
        Not a number, an unknown unit, or a unit of another dimension than ``unit``.
    """
    if not _UNITS:
        _init_units()
    if isinstance(value, bool):
        raise ValueError(f"{name} = {value!r}: expected a number or '<number> <unit>'")
    if isinstance(value, (int, float)):
        v = float(value)
    elif isinstance(value, str):
        m = _QUANTITY.match(value)
        if not m:
            raise ValueError(f"{name} = {value!r}: expected a number or '<number> <unit>'")
        number, text = m.group(1), m.group(2)
        v = float(number)
        if text == "%":
            v = float(Decimal(number).scaleb(-2))
        elif text:
            if text not in _UNITS:
                raise ValueError(f"{name} = {value!r}: unknown unit {text!r}; known: "
                                 f"{sorted(_UNITS)}")
            si, factor = _UNITS[text]
            field_si = "rad" if unit == "deg" else unit
            if field_si is not None and field_si not in ("", "-") and si != field_si:
                raise ValueError(f"{name} = {value!r}: unit {text!r} is {si}, the field "
                                 f"is in {unit}")
            if unit == "deg":  # a degree field: degrees as given, other angles converted
                v = v if text == "deg" else math.degrees(v * factor)
            elif text in _EXACT:
                v = float(Decimal(number) * _EXACT[text])
            else:
                v = v * factor
    else:
        raise ValueError(f"{name} = {value!r}: expected a number or '<number> <unit>'")
    if not math.isfinite(v):
        raise ValueError(f"{name} = {value!r} [{unit}] must be finite")
    return v


@dataclass(frozen=True)
class Distribution:
    """A sampled quantity.

    Attributes
    ----------
    kind : {"uniform", "normal", "log-uniform"}
    low, high : float
        Bounds (uniform, log-uniform), SI or factor.
    mean, std : float
        Normal distribution moments, SI or factor.
    """

    kind: str
    low: float = math.nan
    high: float = math.nan
    mean: float = math.nan
    std: float = math.nan

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` draws [SI or factor]."""
        if self.kind == "uniform":
            return rng.uniform(self.low, self.high, n)
        if self.kind == "log-uniform":
            return np.exp(rng.uniform(math.log(self.low), math.log(self.high), n))
        return rng.normal(self.mean, self.std, n)


def _distribution(table: Mapping[str, Any], unit: str | None, name: str) -> Distribution:
    kind = table.get("distribution")
    if kind not in _DISTRIBUTIONS:
        raise ValueError(f"{name}.distribution = {kind!r}: one of {_DISTRIBUTIONS}")
    q = {k: parse_quantity(table[k], unit, f"{name}.{k}") for k in ("low", "high", "mean", "std")
         if k in table}
    if kind in ("uniform", "log-uniform"):
        if "low" not in q or "high" not in q:
            raise ValueError(f"{name}: a {kind} distribution needs low and high")
        if not q["low"] < q["high"]:
            raise ValueError(f"{name}: low = {table['low']!r} must be below high = "
                             f"{table['high']!r}")
        if kind == "log-uniform" and q["low"] <= 0:
            raise ValueError(f"{name}: log-uniform needs low > 0, got {table['low']!r}")
        return Distribution(kind, low=q["low"], high=q["high"])
    if "mean" not in q or "std" not in q or q["std"] < 0:
        raise ValueError(f"{name}: a normal distribution needs mean and std >= 0")
    return Distribution(kind, mean=q["mean"], std=q["std"])


@dataclass(frozen=True)
class Quantity:
    """One swept quantity: a grid (``values``) or a distribution.

    Attributes
    ----------
    name : str
        Dimension / coordinate name.
    group : {"parameter", "scenario"}
    unit : str
        SI unit of the values ("-" for factors).
    values : tuple[float, ...] or None
        Grid values; None for a sampled quantity.
    distribution : Distribution or None
    fields : tuple[str, ...]
        EHAParams dotted paths set (parameters only).
    relative : bool
        The values multiply the nominal values of ``fields``.
    """

    name: str
    group: str
    unit: str
    values: tuple[Any, ...] | None = None
    distribution: Distribution | None = None
    fields: tuple[str, ...] = ()
    relative: bool = False

    @property
    def sampled(self) -> bool:
        return self.distribution is not None


def _param_fields(params: Any, prefix: str = "") -> dict[str, tuple[str, Any]]:
    """Dotted path -> (unit, value) of every numeric leaf of a params dataclass."""
    out: dict[str, tuple[str, Any]] = {}
    for f in fields(params):
        v = getattr(params, f.name)
        path = f"{prefix}{f.name}"
        if is_dataclass(v):
            out.update(_param_fields(v, path + "."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[path] = (f.metadata.get("unit", ""), v)
    return out


#: the keys of one parameter axis's table
_AXIS_KEYS = frozenset({"fields", "relative", "values", "distribution", "low", "high", "mean",
                        "std"})


def _flat_parameters(tables: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """The ``[parameters]`` tables with TOML's nested form of a dotted path flattened:
    ``[parameters.pump.internal_leakage_pos]`` (a table ``pump`` holding only tables, none
    of them an axis key) is the axis ``"pump.internal_leakage_pos"``, as the quoted
    ``[parameters."pump.internal_leakage_pos"]`` is."""
    out: dict[str, Any] = {}
    for name, table in tables.items():
        if (isinstance(table, Mapping) and table and not (set(table) & _AXIS_KEYS)
                and all(isinstance(v, Mapping) for v in table.values())):
            out.update(_flat_parameters(table, f"{prefix}{name}."))
        else:
            out[f"{prefix}{name}"] = table
    return out


def _resolve_field(name: str, leaves: Mapping[str, tuple[str, Any]]) -> str:
    if name in leaves:
        return name
    hits = [p for p in leaves if p.rsplit(".", 1)[-1] == name]
    if len(hits) == 1:
        return hits[0]
    if not hits:
        raise ValueError(f"parameters.{name}: no EHAParams field of that name; known: "
                         f"{sorted(leaves)}")
    raise ValueError(f"parameters.{name}: ambiguous, give the path: one of {hits}")


def set_field(params: Any, path: str, value: float) -> Any:
    """``params`` with the dotted field ``path`` replaced (nested frozen dataclasses)."""
    head, _, rest = path.partition(".")
    if not rest:
        return replace(params, **{head: value})
    return replace(params, **{head: set_field(getattr(params, head), rest, value)})


def get_field(params: Any, path: str) -> float:
    for part in path.split("."):
        params = getattr(params, part)
    return float(params)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep spec (module docstring). Build with :func:`load_spec`.

    Attributes
    ----------
    raw : dict
        The spec as read (TOML tables).
    name : str
    seed : int
    samples : int
    metrics : tuple[str, ...]
    targets : dict[str, tuple[str, float]]
        metric -> (">=" or "<=", value).
    n_harmonics : int
    plant_preset : str
    plant_options : dict
    params_file : str or None
    quantities : tuple[Quantity, ...]
        Parameter then scenario quantities, spec order.
    scenario : dict
        Fixed Scenario fields (SI).
    controllers : tuple[str, ...]
    controller_options : dict[str, dict]
    """

    raw: dict[str, Any]
    name: str
    seed: int
    samples: int
    metrics: tuple[str, ...]
    targets: dict[str, tuple[str, float]]
    n_harmonics: int
    plant_preset: str
    plant_options: dict[str, Any]
    params_file: str | None
    quantities: tuple[Quantity, ...]
    scenario: dict[str, Any]
    controllers: tuple[str, ...]
    controller_options: dict[str, dict[str, Any]] = field(default_factory=dict)

    # ---------------------------------------------------------------- structure
    @property
    def grid(self) -> tuple[Quantity, ...]:
        return tuple(q for q in self.quantities if not q.sampled)

    @property
    def sampled(self) -> tuple[Quantity, ...]:
        return tuple(q for q in self.quantities if q.sampled)

    @property
    def dims(self) -> tuple[str, ...]:
        return ("controller", *(q.name for q in self.grid), "sample")

    @property
    def shape(self) -> tuple[int, ...]:
        return (len(self.controllers), *(len(q.values) for q in self.grid), self.samples)

    @property
    def n_runs(self) -> int:
        return int(np.prod(self.shape))

    def fingerprint(self) -> str:
        """SHA-256 of the canonical spec (sorted JSON)."""
        return hashlib.sha256(json.dumps(self.raw, sort_keys=True, default=str).encode()
                              ).hexdigest()

    def draws(self) -> dict[str, np.ndarray]:
        """Sampled values per sampled quantity, shape (samples,) [SI or factor]; one
        generator seeded by ``seed``, quantities in spec order."""
        rng = np.random.default_rng(self.seed)
        return {q.name: q.distribution.sample(rng, self.samples) for q in self.sampled}

    def nominal_params(self) -> Any:
        from acsr.params import EHAParams, load_toml

        if self.params_file:
            p = load_toml(self.params_file)
            if not isinstance(p, EHAParams):
                raise ValueError(f"plant.params = {self.params_file!r}: holds a "
                                 f"{type(p).__name__}, expected EHAParams")
            return p
        from plants import ResonantEHA

        return getattr(ResonantEHA, self.plant_preset)().params

    def run_values(self, index: int) -> dict[str, Any]:
        """Coordinates of run ``index`` (C order over :attr:`shape`): ``controller``,
        the grid values, ``sample`` and the sampled values."""
        idx = np.unravel_index(index, self.shape)
        out: dict[str, Any] = {"controller": self.controllers[idx[0]]}
        for q, i in zip(self.grid, idx[1:-1]):
            out[q.name] = q.values[i]
        s = int(idx[-1])
        out["sample"] = s
        # (the draws computed once per spec: every run's coordinates read them; the spec
        # is frozen, so they cannot change)
        draws = self.__dict__.get("_draws")
        if draws is None:
            draws = self.draws()
            object.__setattr__(self, "_draws", draws)
        for name, vals in draws.items():
            out[name] = float(vals[s])
        return out


def _quantity_unit(name: str) -> str:
    return {"frequency_hz": "Hz", "amplitude_m": "m", "duration_s": "s", "noise": "N",
            "offset_torque_nm": "N m", "force_amplitude_n": "N", "phase_error_deg": "deg",
            "gain_error": "-"}.get(name, "")


_SCENARIO_KEYS = ("frequency_hz", "amplitude_m", "duration_s", "noise", "offset_torque_nm",
                  "force_amplitude_n", "rotor_speed", "harmonics", "phase_error_deg",
                  "gain_error")


class SweepSpecError(ValueError):
    """A sweep spec (or its results folder) refused before any run: the message names the
    field, the value and its unit. ``acsr sweep`` prints it on one line and exits 2."""


def load_spec(spec: str | Path | Mapping[str, Any]) -> SweepSpec:
    """Parse and validate a spec (TOML path, TOML text or dict).

    Raises :class:`SweepSpecError` (a ``ValueError``) naming the field, value and unit on
    any problem, before a run starts (:func:`_check_buildable` says what is checked and
    what is left to the runs). A :class:`~pathlib.Path` is always a file; a string is a
    file when it is one line ending in ``.toml``, else TOML text."""
    if isinstance(spec, SweepSpec):
        return spec
    try:
        return _load_spec(spec)
    except SweepSpecError:
        raise
    except ValueError as exc:  # (the parsers' and the dataclasses' checks)
        raise SweepSpecError(str(exc)) from exc


def _load_spec(spec: str | Path | Mapping[str, Any]) -> SweepSpec:
    if isinstance(spec, Mapping):
        raw = json.loads(json.dumps(dict(spec)))
        base = Path.cwd()
    else:
        text = str(spec)
        path = Path(text)
        if isinstance(spec, Path) or ("\n" not in text and path.suffix == ".toml"):
            if not path.is_file():
                raise SweepSpecError(f"sweep spec {text!r}: no such file")
            try:
                raw = tomllib.loads(path.read_text())
            except tomllib.TOMLDecodeError as exc:
                raise SweepSpecError(f"sweep spec {text}: TOML syntax error: {exc}") from exc
            except (OSError, UnicodeDecodeError) as exc:
                raise SweepSpecError(f"sweep spec {text}: cannot be read: {exc}") from exc
            base = path.resolve().parent
        else:
            try:
                raw = tomllib.loads(text)
            except tomllib.TOMLDecodeError as exc:
                raise SweepSpecError(f"sweep spec (TOML text): TOML syntax error: {exc}"
                                     ) from exc
            base = Path.cwd()
    unknown = set(raw) - {"sweep", "plant", "parameters", "scenario", "controllers"}
    if unknown:
        raise ValueError(f"sweep spec: unknown table(s) {sorted(unknown)}")
    sw = dict(raw.get("sweep", {}))
    name = str(sw.get("name", "sweep"))
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise ValueError(f"sweep.name = {name!r}: letters, digits, '_', '-', '.'")
    seed = sw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"sweep.seed = {seed!r}: a non-negative integer")
    samples = sw.get("samples", 1)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"sweep.samples = {samples!r}: an integer >= 1")
    n_h = sw.get("n_harmonics", 5)
    if isinstance(n_h, bool) or not isinstance(n_h, int) or n_h < 1:
        raise ValueError(f"sweep.n_harmonics = {n_h!r}: an integer >= 1")
    from acsr.study import metric_names

    known = set(metric_names(n_h))
    metrics = tuple(sw.get("metrics", [m for m in DEFAULT_METRICS if m in known]))
    bad = [m for m in metrics if m not in known]
    if bad:
        raise ValueError(f"sweep.metrics: unknown {bad}; known: {sorted(known)}")
    targets = {}
    for m, t in dict(sw.get("targets", DEFAULT_TARGETS)).items():
        mt = re.fullmatch(r"\s*(>=|<=)\s*(\S+)\s*", str(t))
        if m not in known or not mt:
            raise ValueError(f"sweep.targets.{m} = {t!r}: a metric and '>= value' or "
                             "'<= value'")
        targets[m] = (mt.group(1), float(mt.group(2)))
    extra = set(sw) - {"name", "seed", "samples", "metrics", "targets", "n_harmonics"}
    if extra:
        raise ValueError(f"sweep: unknown key(s) {sorted(extra)}")

    pl = dict(raw.get("plant", {}))
    preset = pl.get("preset", "proof_of_concept")
    if preset not in PLANT_PRESETS:
        raise ValueError(f"plant.preset = {preset!r}: one of {PLANT_PRESETS}")
    params_file = pl.get("params")
    if params_file is not None:
        pf = Path(params_file)
        params_file = str(pf if pf.is_absolute() else base / pf)
        if not Path(params_file).is_file():
            raise ValueError(f"plant.params = {pl['params']!r}: no such file")
    options = dict(pl.get("options", {}))
    extra = set(pl) - {"preset", "params", "options"}
    if extra:
        raise ValueError(f"plant: unknown key(s) {sorted(extra)}")

    from acsr.params import EHAParams, load_toml

    nominal = load_toml(params_file) if params_file else (
        EHAParams.table_5_2() if preset == "proof_of_concept" else EHAParams.table_4_2())
    leaves = _param_fields(nominal)
    quantities: list[Quantity] = []
    for pname, table in _flat_parameters(dict(raw.get("parameters", {}))).items():
        if not isinstance(table, Mapping):
            raise ValueError(f"parameters.{pname}: a table (values = [...] or distribution)")
        relative = bool(table.get("relative", False))
        paths = tuple(_resolve_field(f, leaves) for f in table.get("fields", [pname]))
        units = {leaves[p][0] for p in paths}
        unit = "-" if relative else units.pop()
        if not relative and units:
            raise ValueError(f"parameters.{pname}: fields of different units; use relative")
        extra = set(table) - {"fields", "relative", "values", "distribution", "low", "high",
                              "mean", "std"}
        if extra:
            raise ValueError(f"parameters.{pname}: unknown key(s) {sorted(extra)}")
        qunit = None if relative else unit
        if "values" in table:
            if not isinstance(table["values"], list):
                raise ValueError(f"parameters.{pname}.values = {table['values']!r}: a list")
            vals = tuple(parse_quantity(v, qunit, f"parameters.{pname}.values")
                         for v in table["values"])
            if not vals:
                raise ValueError(f"parameters.{pname}.values is empty")
            _check_unique(f"parameters.{pname}.values", table["values"], vals, unit)
            quantities.append(Quantity(pname, "parameter", unit, values=vals, fields=paths,
                                       relative=relative))
        else:
            quantities.append(Quantity(pname, "parameter", unit,
                                       distribution=_distribution(table, qunit,
                                                                  f"parameters.{pname}"),
                                       fields=paths, relative=relative))
    fixed: dict[str, Any] = {}
    for key, value in dict(raw.get("scenario", {})).items():
        if key not in _SCENARIO_KEYS:
            raise ValueError(f"scenario.{key}: unknown; one of {_SCENARIO_KEYS}")
        unit = _quantity_unit(key)
        if key in ("rotor_speed", "harmonics"):
            if key == "rotor_speed" and isinstance(value, list):
                if not value:
                    raise ValueError("scenario.rotor_speed is empty")
                _check_unique("scenario.rotor_speed", value,
                              [json.dumps(v, sort_keys=True) for v in value], "")
                quantities.append(Quantity(key, "scenario", "", values=tuple(value)))
            else:
                fixed[key] = value
            continue
        # (a *_deg field is in degrees: "45 deg" is 45, "1 rad" 57.3; parse_quantity)
        if isinstance(value, Mapping):
            quantities.append(Quantity(key, "scenario", unit,
                                       distribution=_distribution(value, unit,
                                                                  f"scenario.{key}")))
        elif isinstance(value, list):
            vals = tuple(parse_quantity(v, unit, f"scenario.{key}") for v in value)
            if not vals:
                raise ValueError(f"scenario.{key} is empty")
            _check_unique(f"scenario.{key}", value, vals, unit)
            quantities.append(Quantity(key, "scenario", unit, values=vals))
        else:
            fixed[key] = parse_quantity(value, unit, f"scenario.{key}")
    names = [q.name for q in quantities]
    if len(set(names)) != len(names) or {"controller", "sample"} & set(names):
        raise ValueError(f"sweep spec: axis names must be unique and not 'controller' / "
                         f"'sample': {names}")
    ct = dict(raw.get("controllers", {}))
    cnames = tuple(ct.pop("names", ["hhc"]))
    from acsr.study import CONTROLLERS

    for c in cnames:
        if c not in CONTROLLERS:
            raise ValueError(f"controllers.names: {c!r} unknown; one of {sorted(CONTROLLERS)}")
    if len(set(cnames)) != len(cnames) or not cnames:
        raise ValueError(f"controllers.names = {list(cnames)}: non-empty, no repeats")
    for c in ct:
        if c not in cnames:
            raise ValueError(f"controllers.{c}: options for a controller not in names")
        if not isinstance(ct[c], Mapping):
            raise ValueError(f"controllers.{c} = {ct[c]!r}: a table of constructor options")
        _check_controller_options(c, ct[c])
    if samples > 1 and not any(q.sampled for q in quantities) and not _has_noise(
            fixed, quantities):
        raise ValueError(f"sweep.samples = {samples} but nothing is sampled (no "
                         "distribution) and scenario.noise = 0: the samples would be "
                         "identical repeats; give a distribution or noise > 0, or "
                         "samples = 1")
    spec = SweepSpec(raw=raw, name=name, seed=seed, samples=samples, metrics=metrics,
                     targets=targets, n_harmonics=n_h, plant_preset=preset,
                     plant_options=options, params_file=params_file,
                     quantities=tuple(quantities), scenario=fixed, controllers=cnames,
                     controller_options={c: dict(v) for c, v in ct.items()})
    if spec.n_runs > _MAX_RUNS:
        raise SweepSpecError(f"sweep: {spec.n_runs} runs (dims "
                             + ", ".join(f"{d} = {n}" for d, n in zip(spec.dims, spec.shape))
                             + f") exceed {_MAX_RUNS}; reduce sweep.samples or the grids")
    _check_buildable(spec)
    return spec


def _check_unique(name: str, given: list[Any], values: Any, unit: str) -> None:
    """Refuse repeated grid values: a duplicated coordinate makes ``ds.sel`` of it
    ambiguous (and the runs at it repeats)."""
    seen: dict[Any, Any] = {}
    for g, v in zip(given, values):
        if v in seen:
            raise ValueError(f"{name}: {seen[v]!r} and {g!r} are the same value ({v} "
                             f"{unit or '-'}); a grid value may appear once")
        seen[v] = g


def _check_controller_options(name: str, options: Mapping[str, Any]) -> None:
    """Refuse an option the controller's constructor does not take (at load time, with
    the valid ones listed: a typo would otherwise fail every run with a TypeError)."""
    import inspect

    from acsr.study import CONTROLLERS

    cls_name = CONTROLLERS.get(name)
    if cls_name is None:
        if options:
            raise ValueError(f"controllers.{name}: the passive strut takes no options, got "
                             f"{sorted(options)}")
        return
    import controllers

    sig = inspect.signature(getattr(controllers, cls_name).__init__)
    params = [p for p in sig.parameters.values() if p.name != "self"]
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return
    valid = sorted(p.name for p in params if p.kind in (
        inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY))
    bad = sorted(set(options) - set(valid))
    if bad:
        raise ValueError(f"controllers.{name}: unknown option(s) {bad} of {cls_name}; valid: "
                         f"{valid}")


def _has_noise(fixed: Mapping[str, Any], quantities: Any) -> bool:
    if float(fixed.get("noise", 0.0)) > 0.0:
        return True
    return any(q.name == "noise" and q.values is not None and max(q.values) > 0.0
               for q in quantities)


def _sample_rate_hz() -> float:
    """Sample rate of every sweep run [Hz]: :func:`acsr.simulate`'s default (the sweep
    sets none); the Nyquist and size checks use it."""
    import inspect

    from acsr.loop import simulate

    return float(inspect.signature(simulate).parameters["sample_rate_hz"].default)


def _last_revolutions() -> float:
    """The metrics' analysis window [rev]: :func:`acsr.study.evaluate`'s default (the
    sweep sets none)."""
    import inspect

    from acsr.study import evaluate

    return float(inspect.signature(evaluate).parameters["last_revolutions"].default)


#: Recorded bytes per sample of one run [B]: measured 368 B for the proof-of-concept EHA
#: (23 float64 channels of the closed loop, and as many of its passive reference),
#: rounded up. Used for the size check only.
_BYTES_PER_SAMPLE = 400
#: Most recorded data one run may hold [B]: 1 GiB (about 2.7e6 samples, 1342 s of plant
#: time at 2 kHz). A run holds its record in memory until measured, one per worker
#: process at once: 2 workers on this 23 GiB, 2-core machine stay at a few GiB, and a run
#: of that length takes minutes (about 100 plant-s/s on 2 cores, docs/performance.md); a
#: duration beyond is a typo (1e9 s asked for 14.6 TiB) or a study for another tool.
_MAX_RUN_BYTES = 1 << 30

#: Most runs in one sweep: 1e6 (each is a file in DIR/runs, ~1 kB, and a row of the
#: dataset; at the ~1 CPU-s a 2 s run takes, 1e6 runs are ~6 days on 2 cores): beyond
#: is a typo (``samples = 1e9``), refused before the draws are allocated.
_MAX_RUNS = 1_000_000

#: most scenario combinations checked one by one before the runs (beyond: every axis's
#: values one at a time, the others at their first value)
_MAX_CHECKED_COMBINATIONS = 4096


def _candidates(spec: SweepSpec, q: Quantity) -> list[tuple[str, Any, Any]]:
    """(spec field, value, value as given) of every value of ``q`` checked before the
    runs: each grid value; a uniform / log-uniform distribution's bounds (every draw lies
    between them); a normal distribution's mean (it has no bounds: a draw in its tail
    outside the field's valid range fails that run, recorded)."""
    table = "parameters" if q.group == "parameter" else "scenario"
    tables = spec.raw.get(table, {})
    given = (_flat_parameters(tables) if q.group == "parameter" else tables).get(q.name, {})
    if not q.sampled:
        if q.group == "parameter":
            return [(f"{table}.{q.name}.values[{i}]", v, given["values"][i])
                    for i, v in enumerate(q.values)]
        return [(f"{table}.{q.name}[{i}]", v, given[i]) for i, v in enumerate(q.values)]
    d = q.distribution
    keys = ("mean",) if d.kind == "normal" else ("low", "high")
    return [(f"{table}.{q.name}.{k}", getattr(d, k), given.get(k)) for k in keys]


def _shown(field_name: str, given: Any, value: Any, unit: str) -> str:
    """``field = <as given> (<value> <unit>)`` for an error message."""
    if isinstance(value, Mapping):
        return f"{field_name} = {value!r}"
    text = f"{value}" if unit in ("", "-") else f"{value} {unit}"
    return f"{field_name} = {given!r} ({text})" if isinstance(given, str) else \
        f"{field_name} = {text}"


def _check_buildable(spec: SweepSpec) -> None:
    """Everything a run can be refused for that is known before the runs, as a
    ``ValueError`` naming the field, value and unit (so that no sweep records every run
    "failed"):

    - the nominal plant and each controller (its options) build;
    - every parameter value a run can take is valid for its field (each grid value and
      each distribution bound, or a normal distribution's mean, set on the nominal
      parameters with the others nominal: the parameter dataclasses' own checks). Left to
      the runs (recorded "failed"): a normal draw in its tail outside the field's range,
      and checks of the assembled plant (e.g. ``ResonantEHA``'s motor inertia above the
      pump-gear inertia) or of a combination of parameter values;
    - every scenario the grid and distribution bounds combine into builds
      (:class:`acsr.Scenario`'s checks), with each harmonic order below the Nyquist
      frequency of the runs' sample rate at the fastest rotor speed (as
      :func:`acsr.simulate` checks), a record holding at most ``_MAX_RUN_BYTES``
      (``_BYTES_PER_SAMPLE`` per sample) and spanning the metrics' window
      (``last_revolutions``, 10) at its frequency and rotor-speed schedule;
    - the secondary-path errors (``phase_error_deg``, ``gain_error``) build every
      controller.
    """
    import itertools

    from acsr.loop import _check_nyquist

    nominal = _nominal_plant(spec)
    for q in spec.quantities:
        if q.group != "parameter":
            continue
        for fname, v, given in _candidates(spec, q):
            for path in q.fields:
                new = get_field(nominal.params, path) * v if q.relative else v
                try:
                    set_field(nominal.params, path, new)
                except ValueError as exc:
                    extra = (f" (x {get_field(nominal.params, path):.6g} nominal = "
                             f"{new:.6g} for {path})" if q.relative else "")
                    raise SweepSpecError(f"{_shown(fname, given, v, q.unit)}{extra}: {exc}"
                                         ) from exc
    fs = _sample_rate_hz()
    window = _last_revolutions()
    scen = [q for q in spec.quantities if q.group == "scenario"
            and q.name not in _CONTROLLER_SCENARIO]
    axes = [_candidates(spec, q) for q in scen]
    if math.prod(len(a) for a in axes) <= _MAX_CHECKED_COMBINATIONS:
        combos = list(itertools.product(*axes))
    else:  # each axis's values with the others at their first
        combos = [tuple(a[0] for a in axes)]
        for k, a in enumerate(axes):
            combos.extend(tuple(x if j == k else axes[j][0] for j in range(len(axes)))
                          for x in a[1:])
    for combo in combos:
        values = {q.name: v for q, (_, v, _) in zip(scen, combo)}
        where = ", ".join(_shown(f, g, v, q.unit) for q, (f, v, g) in zip(scen, combo))
        where = f"scenario ({where})" if where else "scenario"
        try:
            sc = _scenario(spec, values, 0)[0]
        except ValueError as exc:
            raise SweepSpecError(f"{where}: {exc}") from exc
        fixed = ", ".join(f"{k} = {v!r}" for k, v in spec.scenario.items()
                          if k in ("duration_s", "frequency_hz") and k not in values)
        if fixed:
            where = f"{where} with {fixed}"
        n = int(round(sc.duration_s * fs))
        size = n * _BYTES_PER_SAMPLE
        if size > _MAX_RUN_BYTES:
            raise SweepSpecError(
                f"{where}: duration_s = {sc.duration_s} s is {n} samples at {fs:g} Hz, "
                f"about {size / 2**30:.3g} GiB of record per run ({_BYTES_PER_SAMPLE} B "
                f"per sample); at most {_MAX_RUN_BYTES / 2**30:g} GiB "
                f"(duration_s <= {_MAX_RUN_BYTES // _BYTES_PER_SAMPLE / fs:.0f} s at "
                f"{fs:g} Hz)")
        try:
            _check_nyquist("Scenario.harmonics", float(np.max(sc.orders)), sc, fs)
            n = sc.n_samples(fs)
        except ValueError as exc:
            raise SweepSpecError(f"{where}: {exc}") from exc
        ph = sc.phase(np.array([0.0, (n - 1) / fs]))
        revs = float(ph[1] - ph[0]) / (2.0 * math.pi)
        if revs < window * (1.0 - 1e-9):  # (acsr.results._window's test)
            raise SweepSpecError(
                f"{where}: duration_s = {sc.duration_s} s spans {revs:.3f} revolutions at "
                f"{fs:g} Hz sampling; the metrics need the last {window:g} revolutions "
                f"(duration_s >= {sc.duration_s * window / revs:.4g} s at this frequency "
                "and rotor speed)")
    ctl = [q for q in spec.quantities if q.name in _CONTROLLER_SCENARIO]
    phases = [(None, float(spec.scenario.get("phase_error_deg", 0.0)), None)]
    gains = [(None, float(spec.scenario.get("gain_error", 1.0)), None)]
    for q in ctl:
        if q.name == "phase_error_deg":
            phases = _candidates(spec, q)
        else:
            gains = _candidates(spec, q)
    for c in spec.controllers:
        for (pf, p, pg), (gf, g, gg) in itertools.product(phases, gains):
            try:
                _controller(spec, c, p, g)
            except (ValueError, TypeError) as exc:
                at = ", ".join(_shown(f, given, v, u) for f, given, v, u in
                               ((pf, pg, p, "deg"), (gf, gg, g, "-")) if f is not None)
                raise SweepSpecError(f"controllers.{c}{' at ' + at if at else ''}: "
                                     f"{exc}") from exc


# ------------------------------------------------------------------ building one run
_PLANTS: dict[Any, Any] = {}


def _nominal_plant(spec: SweepSpec) -> Any:
    from plants import ResonantEHA

    key = (spec.plant_preset, spec.params_file, json.dumps(spec.plant_options, sort_keys=True))
    if key not in _PLANTS:
        base = getattr(ResonantEHA, spec.plant_preset)(**spec.plant_options)
        if spec.params_file:
            base = base.with_options(params=spec.nominal_params())
        _PLANTS.clear()
        _PLANTS[key] = base
    return _PLANTS[key]


def _true_plant(spec: SweepSpec, values: Mapping[str, Any]) -> Any:
    nominal = _nominal_plant(spec)
    params = nominal.params
    changed = False
    for q in spec.quantities:
        if q.group != "parameter":
            continue
        v = float(values[q.name])
        for path in q.fields:
            new = get_field(nominal.params, path) * v if q.relative else v
            params = set_field(params, path, new)
            changed = True
    return nominal.with_options(params=params) if changed else nominal


def _scenario(spec: SweepSpec, values: Mapping[str, Any], sample: int):
    from acsr.scenarios import Scenario

    d = dict(spec.scenario)
    for q in spec.quantities:
        if q.group == "scenario" and q.name in values:
            d[q.name] = values[q.name]
    phase = float(d.pop("phase_error_deg", 0.0))
    gain = float(d.pop("gain_error", 1.0))
    d["seed"] = spec.seed + int(sample)
    base = _default_scenario_dict()
    for k, v in d.items():
        base[k] = v
    if "rotor_speed" in d:
        rs = dict(d["rotor_speed"])
        rs.setdefault("kind", "constant")
        base["rotor_speed"] = rs
    if "harmonics" in d:
        base["harmonics"] = [h if isinstance(h, Mapping) else
                             {"order": h[0], "ratio": h[1], **({"phase_rad": h[2]}
                                                               if len(h) > 2 else {})}
                             for h in d["harmonics"]]
    sc = Scenario.from_dict(base)
    return sc, phase, gain


_DEFAULT_SCENARIO: list[dict[str, Any]] = []


def _default_scenario_dict() -> dict[str, Any]:
    """``Scenario().to_dict()``, built once (a fresh copy of its tables each call)."""
    if not _DEFAULT_SCENARIO:
        from acsr.scenarios import Scenario

        _DEFAULT_SCENARIO.append(Scenario().to_dict())
    d = _DEFAULT_SCENARIO[0]
    return {k: ([dict(x) if isinstance(x, dict) else list(x) for x in v]
                if isinstance(v, list) else dict(v) if isinstance(v, dict) else v)
            for k, v in d.items()}


def _controller(spec: SweepSpec, name: str, phase_deg: float, gain: float) -> Any:
    from acsr.study import make_controller

    opts = dict(spec.controller_options.get(name, {}))
    if name == "passive":
        return None
    if phase_deg != 0.0 or gain != 1.0 or "secondary_path" not in opts:
        from controllers import SecondaryPath

        if "secondary_path" in opts:
            raise ValueError(f"controllers.{name}.secondary_path: set phase_error_deg / "
                             "gain_error in [scenario] instead")
        opts["secondary_path"] = SecondaryPath(phase_offset_deg=phase_deg, gain_factor=gain)
    return make_controller(name, **opts)


def _jsonable(v: Any) -> Any:
    t = type(v)
    if t is float:
        return v if math.isfinite(v) else {"float": repr(v)}
    if t is int or t is str or t is bool or v is None:
        return v
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else {"float": repr(f)}
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, Mapping):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def _unjson(v: Any) -> Any:
    if type(v) in _JSON_SCALARS:  # (most of a record: the abstract Mapping check is slow)
        return v
    if isinstance(v, Mapping) and set(v) == {"float"}:
        return float(v["float"])
    if isinstance(v, Mapping):
        return {k: _unjson(x) for k, x in v.items()}
    return v


_JSON_SCALARS = frozenset({float, int, str, bool, type(None), list})


def run_one(spec_raw: Mapping[str, Any], index: int, passive: Any = None) -> dict[str, Any]:
    """Evaluate run ``index`` of a spec (module-level: sent to worker processes).

    Returns a JSON-able record: ``index``, ``values`` (coordinates), ``metrics`` (the
    kept ones, with ``failed`` and ``error``), ``plant_seconds`` [s], ``wall_time_s`` [s],
    ``cpu_time_s`` [s] (the worker's CPU time for the run: the throughput an idle machine
    would give, ``plant_seconds / cpu_time_s`` per core, whatever else shares it).
    ``passive``: the run's passive reference computed beforehand, or None (evaluated
    here). Any exception of the run itself is recorded, not raised.
    The controller's
    diagnostics are not recorded (``diagnostics_every`` of a whole run: the metrics do
    not read them).
    """
    from acsr.study import evaluate, failed_metrics

    spec = load_spec(spec_raw) if not isinstance(spec_raw, SweepSpec) else spec_raw
    values = spec.run_values(index)
    t0 = time.perf_counter()
    c0 = time.process_time()
    sc = None
    try:
        plant = _true_plant(spec, values)
        sc, phase, gain = _scenario(spec, values, values["sample"])
        ctl = _controller(spec, values["controller"], phase, gain)
        res = evaluate(plant, ctl, sc, model_plant=_nominal_plant(spec), passive=passive,
                       n_harmonics=spec.n_harmonics, diagnostics_every=_NO_DIAGNOSTICS)
        metrics = res.metrics
    except Exception as exc:  # noqa: BLE001 - a failing run is data, not a crash
        metrics = failed_metrics(f"{type(exc).__name__}: {exc}", spec.n_harmonics)
    return _record(spec, index, values, metrics, sc, time.perf_counter() - t0,
                   time.process_time() - c0)


#: ``diagnostics_every`` of a sweep run [samples]: one row at t = 0 only
_NO_DIAGNOSTICS = 1 << 40

#: fewest runs of one drive that go to the workers as batched tasks (:func:`run_batch`)
_BATCH_MIN_RUNS = 12
#: most runs in one batched task: one 16-plant lane block (plants._eha_lanes.NL)
_BATCH_RUNS = 16
#: fewest runs a batched task is cut to when the tasks are spread over the workers
#: (below it a lane call is no faster than the scalar kernel)
_BATCH_MIN_TASK = LANE_MIN_RUNS


def _build(spec: SweepSpec, index: int) -> tuple[dict[str, Any], Any, Any, Any]:
    """Run ``index``'s coordinates, true plant, scenario and controller."""
    values = spec.run_values(index)
    plant = _true_plant(spec, values)
    sc, phase, gain = _scenario(spec, values, values["sample"])
    return values, plant, sc, _controller(spec, values["controller"], phase, gain)


def _record(spec: SweepSpec, index: int, values: Mapping[str, Any],
            metrics: Mapping[str, Any], sc: Any, wall: float, cpu: float,
            batch: int = 1) -> dict[str, Any]:
    keep = {m: metrics.get(m, math.nan) for m in spec.metrics}
    keep["failed"] = bool(metrics.get("failed", False))
    keep["error"] = str(metrics.get("error", ""))
    rec = {"index": int(index), "values": values, "metrics": keep,
           "plant_seconds": float(sc.duration_s) if sc is not None else 0.0,
           "wall_time_s": wall, "cpu_time_s": cpu, "pid": os.getpid()}
    if batch > 1:
        rec["batch_runs"] = int(batch)
    return _jsonable(rec)


def run_batch(spec_raw: Mapping[str, Any], indices: list[int], batch_passive: bool = True,
              lanes: bool = True) -> list[dict[str, Any]]:
    """Evaluate runs ``indices`` of a spec together (module-level: sent to workers): the
    records :func:`run_one` gives for each, bit for bit (same plants, controllers,
    scenarios and :func:`acsr.study.evaluate` code), computed faster: the passive
    references of the runs that share a drive in one batch
    (:func:`acsr.study.passive_references`, the lane kernel on this worker's core,
    ``batch_passive``) and the closed loops side by side
    (:func:`acsr.study.evaluate_many`, their blocks on the lane kernel, ``lanes``).
    ``wall_time_s`` and ``cpu_time_s`` of each record are its share (the task's time over
    its runs; ``batch_runs`` says how many shared it). A run that cannot be built or
    fails is recorded as :func:`run_one` records it."""
    from acsr import study

    spec = load_spec(spec_raw) if not isinstance(spec_raw, SweepSpec) else spec_raw
    t0 = time.perf_counter()
    c0 = time.process_time()
    built: dict[int, Any] = {}
    failed: dict[int, Any] = {}
    for i in indices:
        try:
            built[i] = _build(spec, i)
        except Exception as exc:  # noqa: BLE001 - a failing run is data, not a crash
            failed[i] = (spec.run_values(i), study.failed_metrics(
                f"{type(exc).__name__}: {exc}", spec.n_harmonics), None)
    refs: dict[int, Any] = {}
    groups: dict[str, list[int]] = {}
    for i, (_, _, sc, _) in built.items():
        groups.setdefault(_drive_key(sc), []).append(i)
    if batch_passive:
        for members in groups.values():
            # one reference per distinct true plant (the runs of the controllers on one
            # plant sample share it: the same computation; the metrics read its F_net)
            first: dict[str, int] = {}
            for i in members:
                first.setdefault(_plant_key(spec, built[i][0]), i)
            uniq = list(first.values())
            if len(uniq) < _BATCH_MIN_TASK:
                continue
            # (on the lane kernel from LANE_MIN_RUNS plants: 8 proof-of-concept plants,
            # 2 s at 20 Hz, 0.084 s CPU against 0.133 s one by one, 6: 0.074 / 0.096 s;
            # the same references bit for bit)
            got = study.passive_references(
                [built[i][1] for i in uniq], built[uniq[0]][2], record=("F_net",),
                backend="lanes_serial" if len(uniq) >= LANE_MIN_RUNS else "serial",
                scenarios=[built[i][2] for i in uniq])
            by_plant = {k: r for k, r in zip(first, got)}
            for i in members:
                r = by_plant[_plant_key(spec, built[i][0])]
                # (a passive controller's run is its own reference, with every output
                # recorded: the F_net-only one would lose its power and shaft metrics)
                if r is not None and built[i][3] is not None:
                    refs[i] = r
    nominal = _nominal_plant(spec)
    results: dict[int, Any] = {}
    for members in groups.values():  # one drive at a time (a plant's reset sets its model)
        runs = [{"plant": built[i][1], "controller": built[i][3], "scenario": built[i][2],
                 "model_plant": nominal, "passive": refs.get(i),
                 "n_harmonics": spec.n_harmonics, "diagnostics_every": _NO_DIAGNOSTICS}
                for i in members]
        results.update(zip(members, study.evaluate_many(runs, lanes=lanes)))
    wall = (time.perf_counter() - t0) / max(len(indices), 1)
    cpu = (time.process_time() - c0) / max(len(indices), 1)
    out = []
    for i in indices:
        if i in failed:
            values, metrics, sc = failed[i]
        else:
            values, _, sc, _ = built[i]
            res = results[i]
            metrics = res.metrics if not isinstance(res, BaseException) else \
                study.failed_metrics(f"{type(res).__name__}: {res}", spec.n_harmonics)
        out.append(_record(spec, i, values, metrics, sc, wall, cpu, len(indices)))
    return out


def _task(fn: str, spec_raw: Mapping[str, Any], index: int | None = None,
          indices: list[int] | None = None, batch_passive: bool = True) -> Any:
    """One task of :func:`run` (module-level: sent to workers): :func:`run_one` for
    ``fn="one"``, :func:`run_batch` (a list of records) for ``fn="batch"``."""
    if fn == "one":
        return run_one(spec_raw, int(index))
    return run_batch(spec_raw, list(indices), batch_passive=batch_passive)


def _plant_key(spec: SweepSpec, values: Mapping[str, Any]) -> str:
    """What decides a run's true plant (:func:`_true_plant`): its parameter values."""
    return json.dumps(_jsonable({q.name: values[q.name] for q in spec.quantities
                                 if q.group == "parameter"}), sort_keys=True, default=repr)


def _drive_key(sc: Any) -> str:
    return json.dumps(_jsonable({**sc.to_dict(), "seed": None}), sort_keys=True,
                      default=repr)


def _tasks(spec: SweepSpec, todo: list[int], n_workers: int, batch: bool
           ) -> list[list[int]]:
    """``todo`` cut into tasks: runs sharing a drive, at least ``_BATCH_MIN_RUNS`` of
    them, in tasks of ``_BATCH_MIN_TASK`` .. ``_BATCH_RUNS`` runs (as many as the workers
    when the group allows; beyond one round, a whole number of rounds of the workers when
    the group allows); every other run alone."""
    groups: dict[str, list[int]] = {}
    single: list[list[int]] = []
    # a run's drive key depends on its scenario quantities only (its seed, from the
    # sample, is not in the key, and phase_error_deg / gain_error, parsed numbers, are the
    # controllers'): it is computed once per distinct set of their values (None: the
    # scenario cannot be built)
    keys: dict[str, str | None] = {}
    scenario_q = [q.name for q in spec.quantities
                  if q.group == "scenario" and q.name not in _CONTROLLER_SCENARIO]
    for i in todo:
        if not batch:
            single.append([i])
            continue
        try:
            values = spec.run_values(i)
            memo = json.dumps([values.get(n) for n in scenario_q], default=repr)
            if memo not in keys:
                try:
                    keys[memo] = _drive_key(_scenario(spec, values, values["sample"])[0])
                except Exception:  # noqa: BLE001 - run_one records it
                    keys[memo] = None
            key = keys[memo]
        except Exception:  # noqa: BLE001 - run_one records it
            key = None
        if key is None:
            single.append([i])
            continue
        groups.setdefault(key, []).append(i)
    tasks: list[list[int]] = []
    per_controller = spec.n_runs // max(len(spec.controllers), 1)
    for members in groups.values():
        if len(members) < _BATCH_MIN_RUNS:
            single.extend([i] for i in members)
            continue
        # the controllers' runs on one plant sample side by side (one passive reference)
        members.sort(key=lambda i: (i % per_controller, i))
        n = max(-(-len(members) // _BATCH_RUNS),
                min(max(1, n_workers), len(members) // _BATCH_MIN_TASK))
        w = max(1, n_workers)
        if n > w:  # whole rounds of the workers: none idle while the last tasks run
            n = max(n, min(-(-n // w) * w, len(members) // _BATCH_MIN_TASK))
        tasks.extend([int(i) for i in part] for part in np.array_split(members, n))
    return sorted(tasks + single, key=lambda t: t[0])

# ------------------------------------------------------------------ persistence
def _run_path(directory: Path, index: int) -> Path:
    return directory / "runs" / f"{index:06d}.json"


def _write_record(directory: Path, record: Mapping[str, Any]) -> None:
    from acsr._io import atomic_write_text

    atomic_write_text(_run_path(directory, int(record["index"])),
                      json.dumps(record, sort_keys=True) + "\n")


def _read_records(directory: Path, n_runs: int) -> dict[int, dict[str, Any]]:
    out: dict[int, dict[str, Any]] = {}
    folder = directory / "runs"
    if not folder.is_dir():
        return out
    for p in folder.glob(".*.tmp.json"):  # a writer killed before its rename
        p.unlink(missing_ok=True)
    for p in folder.glob("[0-9]*.json"):
        try:
            rec = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # cannot happen with atomic writes; a foreign file is ignored
        i = int(rec.get("index", -1))
        if 0 <= i < n_runs and p.name == f"{i:06d}.json":
            out[i] = _unjson(rec)
    return out


def _claim_directory(spec: SweepSpec, directory: Path) -> None:
    from acsr._io import atomic_write_text

    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "spec.json"
    fp = spec.fingerprint()
    if path.exists():
        old = json.loads(path.read_text())
        if old.get("fingerprint") != fp:
            raise SweepSpecError(f"--out {directory}: holds the runs of another spec "
                             f"({old.get('name')!r}, fingerprint {old.get('fingerprint')!r}); "
                             "use a new folder")
        return
    atomic_write_text(path, json.dumps({"name": spec.name, "fingerprint": fp,
                                        "spec": spec.raw}, indent=2, sort_keys=True) + "\n")


# ------------------------------------------------------------------ the sweep
@dataclass
class SweepResult:
    """What :func:`run` produced.

    Attributes
    ----------
    dataset : xarray.Dataset
    directory : Path
    paths : dict[str, Path]
        ``netcdf``, ``csv``, ``summary`` and the figures.
    n_runs, n_computed, n_reused, n_failed : int
        Runs in the spec, computed by this call, read back from ``runs/``, failed.
    throughput : float
        Plant-seconds simulated per wall-second by this call's map [s/s] (NaN when
        nothing was computed); the workers' start-up and first-use loading are in it, a
        cluster's own start (``summary["execution"]["cluster_setup_s"]``) is not.
    wall_time_s : float
        Wall time of this call's map [s].
    summary : dict
    """

    dataset: Any
    directory: Path
    paths: dict[str, Path]
    n_runs: int
    n_computed: int
    n_reused: int
    n_failed: int
    throughput: float
    wall_time_s: float
    summary: dict[str, Any]


def run(spec: str | Path | Mapping[str, Any] | SweepSpec, out: str | Path | None = None, *,
        n_jobs: int | None = None, cluster: str | None = None, scheduler: str | None = None,
        progress: bool = True, figures: bool = True, command: str | None = None,
        batch_passive: bool = True, batch: bool = True) -> SweepResult:
    """Run a sweep (module docstring) and write its results under ``out``.

    Parameters
    ----------
    spec : path, TOML text, dict or SweepSpec
    out : path or None
        Results folder (default ``results/sweeps/<name>``).
    n_jobs : int or None
        Local worker processes (None: the CPUs available; 1: in this process). With a
        cluster: ignored (the cluster's workers run the jobs).
    cluster : {"local"} or None
        ``"local"``: start a ``distributed.LocalCluster`` (processes, one thread each,
        ``n_jobs`` workers, its background work made rare:
        :func:`acsr.parallel.local_cluster`) for this sweep.
    scheduler : str or None
        Address of a running dask scheduler (``tcp://host:8786``).
    progress : bool
        tqdm bar over finished runs.
    figures : bool
        Write the figures.
    command : str or None
        Command line recorded in the summary.
    batch_passive : bool
        A batched task (``batch``) computes its runs' passive references in one batch
        (``plants.simulate_batch`` on the lane kernel: bit for bit the references each
        run would compute, several times faster per plant); False: each run its own.
    batch : bool
        Runs sharing a drive, at least ``_BATCH_MIN_RUNS`` of them, go to the workers as
        tasks of up to ``_BATCH_RUNS`` runs (:func:`run_batch`: closed loops advanced
        side by side on the lane kernel, the same results as :func:`run_one` bit for
        bit); False: one task per run.
    """
    from acsr.parallel import parallel_map

    spec = load_spec(spec)
    if cluster is not None and cluster != "local":
        raise SweepSpecError(f"cluster = {cluster!r}: 'local' or None")
    if cluster is not None and scheduler is not None:
        raise SweepSpecError("give cluster='local' or scheduler=ADDRESS, not both")
    directory = Path(out) if out is not None else Path("results") / "sweeps" / spec.name
    _claim_directory(spec, directory)
    done = _read_records(directory, spec.n_runs)
    todo = [i for i in range(spec.n_runs) if i not in done]

    def jobs_of(n_workers: int) -> list[dict[str, Any]]:
        jobs: list[dict[str, Any]] = []
        for task in _tasks(spec, todo, n_workers, batch):
            if len(task) == 1:
                jobs.append({"fn": "one", "spec_raw": spec.raw, "index": task[0]})
            else:
                jobs.append({"fn": "batch", "spec_raw": spec.raw, "indices": task,
                             "batch_passive": batch_passive})
        return jobs

    def keep(i: int, record: Any) -> None:
        for r in (record if isinstance(record, list) else [record]):
            _write_record(directory, r)
            done[int(r["index"])] = _unjson(r)

    backend_info: dict[str, Any] = {"backend": "local processes (joblib)"}
    setup_s = 0.0
    wall = 0.0
    if todo:
        if cluster is None and scheduler is None:
            from acsr.parallel import default_n_jobs

            t0 = time.perf_counter()
            parallel_map(_task, jobs_of(n_jobs or default_n_jobs()), n_jobs=n_jobs,
                         progress=progress, desc=f"sweep {spec.name}", on_result=keep)
            wall = time.perf_counter() - t0
        else:
            from distributed import Client

            ts = time.perf_counter()
            lc = None
            if cluster == "local":
                from acsr.parallel import default_n_jobs, local_cluster

                workers = n_jobs or default_n_jobs()
                lc = local_cluster(workers)
                client = Client(lc)
                backend_info = {"backend": "dask LocalCluster", "workers": workers}
            else:
                client = Client(scheduler)
                backend_info = {"backend": "dask scheduler", "address": scheduler}
            setup_s = time.perf_counter() - ts
            try:
                t0 = time.perf_counter()
                n_workers = len(client.scheduler_info().get("workers", {})) or 1
                parallel_map(_task, jobs_of(n_workers), progress=progress,
                             desc=f"sweep {spec.name}", on_result=keep, backend="dask",
                             client=client)
                wall = time.perf_counter() - t0
            finally:
                client.close()
                if lc is not None:
                    lc.close()
    computed = [done[i] for i in todo if i in done]
    plant_s = sum(r["plant_seconds"] for r in computed)
    throughput = plant_s / wall if computed and wall > 0 else math.nan
    cpu_s = sum(float(r.get("cpu_time_s", math.nan)) for r in computed)
    ds = to_dataset(spec, done)
    paths = _write_outputs(spec, directory, ds, done, figures)
    summary = summarise(spec, ds)
    summary["execution"] = {**backend_info, "n_jobs": n_jobs, "runs_computed": len(computed),
                            "runs_reused": spec.n_runs - len(todo),
                            "cluster_setup_s": setup_s, "wall_time_s": wall,
                            "plant_seconds": plant_s,
                            "throughput_plant_s_per_s": throughput,
                            "cpu_time_s": cpu_s,
                            "cpu_plant_s_per_s_per_core": (plant_s / cpu_s if computed
                                                           and cpu_s > 0 else math.nan)}
    summary["provenance"] = _provenance(spec, command)
    from acsr._io import atomic_write_text, to_jsonable

    atomic_write_text(directory / "summary.json",
                      json.dumps(to_jsonable(summary), indent=2, sort_keys=True) + "\n")
    paths["summary"] = directory / "summary.json"
    n_failed = int(np.sum(ds["failed"].values))
    return SweepResult(ds, directory, paths, spec.n_runs, len(computed),
                       spec.n_runs - len(todo), n_failed, throughput, wall, summary)


def _provenance(spec: SweepSpec, command: str | None) -> dict[str, Any]:
    import platform
    import subprocess
    import sys

    import acsr

    commit = None
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], check=False, capture_output=True,
                                text=True,
                                cwd=Path(__file__).resolve().parent, timeout=10
                                ).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {"acsr_version": acsr.__version__, "git_commit": commit,
            "command": command or " ".join(sys.argv), "seed": spec.seed,
            "python": platform.python_version(), "numpy": np.__version__,
            "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


# ------------------------------------------------------------------ results
def _metric_unit(name: str) -> str:
    from acsr.study import METRICS

    if name in METRICS:
        return METRICS[name][0]
    base = re.sub(r"_h\d+$", "_h{k}", name)
    return METRICS.get(base, ("", ""))[0]


def to_dataset(spec: SweepSpec, records: Mapping[int, Mapping[str, Any]]) -> Any:
    """The runs as an ``xarray.Dataset`` over :attr:`SweepSpec.dims` (missing runs NaN,
    ``completed`` False)."""
    import xarray as xr

    shape = spec.shape
    n = spec.n_runs
    data: dict[str, np.ndarray] = {}
    for m in spec.metrics:
        data[m] = np.full(n, np.nan)
    failed = np.zeros(n, dtype=np.int8)
    completed = np.zeros(n, dtype=np.int8)
    error = np.full(n, "", dtype=object)
    wall = np.full(n, np.nan)
    for i, rec in records.items():
        met = rec["metrics"]
        for m in spec.metrics:
            v = met.get(m, math.nan)
            data[m][i] = float(v) if not isinstance(v, str) else math.nan
        failed[i] = bool(met.get("failed", False))
        error[i] = str(met.get("error", ""))
        completed[i] = 1
        wall[i] = float(rec.get("wall_time_s", math.nan))
    dims = spec.dims
    ds = xr.Dataset()
    for m, arr in data.items():
        ds[m] = (dims, arr.reshape(shape), {"units": _metric_unit(m)})
    ds["failed"] = (dims, failed.reshape(shape), {"units": "-", "meaning": "1: the run failed"})
    ds["completed"] = (dims, completed.reshape(shape), {"units": "-"})
    ds["error"] = (dims, error.reshape(shape).astype(str), {"units": "-"})
    ds["wall_time_s"] = (dims, wall.reshape(shape), {"units": "s"})
    ds = ds.assign_coords(controller=("controller", list(spec.controllers)),
                          sample=("sample", np.arange(spec.samples)))
    for q in spec.grid:
        vals = q.values
        if q.name == "rotor_speed":
            vals = [json.dumps(v, sort_keys=True) for v in vals]
        ds = ds.assign_coords({q.name: (q.name, list(vals))})
        ds[q.name].attrs["units"] = q.unit or "-"
        ds[q.name].attrs["relative"] = int(q.relative)
    for name, vals in spec.draws().items():
        q = next(q for q in spec.sampled if q.name == name)
        ds = ds.assign_coords({name: ("sample", vals)})
        ds[name].attrs.update({"units": q.unit or "-", "relative": int(q.relative),
                               "distribution": json.dumps(q.distribution.__dict__)})
    ds.attrs.update({"sweep_name": spec.name, "seed": spec.seed, "samples": spec.samples,
                     "spec_json": json.dumps(spec.raw, sort_keys=True),
                     "spec_fingerprint": spec.fingerprint(),
                     "plant_preset": spec.plant_preset})
    return ds


def load_dataset(path: str | Path) -> Any:
    """A sweep's netCDF file (or its folder) as an ``xarray.Dataset`` (loaded)."""
    import xarray as xr

    p = Path(path)
    if p.is_dir():
        spec = json.loads((p / "spec.json").read_text())
        p = p / f"{spec['name']}.nc"
    with xr.open_dataset(p, engine="netcdf4") as ds:
        return ds.load()


def _write_outputs(spec: SweepSpec, directory: Path, ds: Any,
                   records: Mapping[int, Mapping[str, Any]], figures: bool) -> dict[str, Path]:
    from acsr._io import atomic_path

    paths: dict[str, Path] = {}
    nc = directory / f"{spec.name}.nc"
    with atomic_path(nc) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4")
    paths["netcdf"] = nc
    csv = directory / f"{spec.name}.csv"
    df = ds.to_dataframe().reset_index()
    with atomic_path(csv) as tmp:
        df.to_csv(tmp, index=False)
    paths["csv"] = csv
    if figures:
        paths.update(_figures(spec, ds, directory))
    return paths


def _meets(spec: SweepSpec, ds: Any) -> Any:
    ok = None
    for m, (op, v) in spec.targets.items():
        x = ds[m]
        cond = (x >= v) if op == ">=" else (x <= v)
        cond = cond & (ds["failed"] == 0) & (ds["completed"] == 1)
        ok = cond if ok is None else ok & cond
    return ok


def sensitivity(spec: SweepSpec, ds: Any, metric: str) -> dict[str, dict[str, float]]:
    """Spearman rank correlation of ``metric`` with each sampled quantity, per
    controller (successful runs, pooled over the grid): controller -> name -> rho."""
    from scipy.stats import spearmanr

    out: dict[str, dict[str, float]] = {}
    for c in spec.controllers:
        sub = ds.sel(controller=c)
        y = sub[metric]
        ok = (sub["failed"] == 0) & (sub["completed"] == 1) & np.isfinite(y)
        res: dict[str, float] = {}
        for q in spec.sampled:
            x = sub[q.name].broadcast_like(y)
            xv, yv = x.values[ok.values], y.values[ok.values]
            if xv.size >= 3 and np.ptp(xv) > 0 and np.ptp(yv) > 0:
                res[q.name] = float(spearmanr(xv, yv).statistic)
            else:
                res[q.name] = math.nan
        out[c] = res
    return out


#: How summary.json's per-metric statistics are computed (written beside them).
STATISTICS_NOTE = (
    "median / p05 / p95 over the successful runs (not failed) whose metric is not NaN, "
    "n of them; a run that never converged (convergence_revolutions = inf) or any other "
    "infinite value is kept: the percentiles are numpy's linear interpolation between "
    "order statistics, and where one of the two is infinite the nearer one, so they are "
    "inf when the inf runs reach that rank. n_inf counts the infinite values (for a "
    "convergence metric: the runs that never converged); 'finite' holds the same "
    "statistics over the finite values only")


def _quantile(v: np.ndarray, q: float) -> float:
    """The ``q`` percentile of ``v`` (no NaN) with infinite values kept: numpy's linear
    interpolation between the bracketing order statistics when both are finite (its
    value bit for bit), the nearer of the two when one is infinite (an interpolation
    towards inf is inf, and numpy's gives NaN at a weight of 0)."""
    if np.all(np.isfinite(v)):
        return float(np.percentile(v, q))
    x = np.sort(v)
    pos = q / 100.0 * (x.size - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, x.size - 1)
    frac = pos - lo
    a, b = float(x[lo]), float(x[hi])
    if frac == 0.0 or a == b:
        return a
    if math.isfinite(a) and math.isfinite(b):  # numpy's lerp (its formula, its value)
        d = b - a
        return a + d * frac if frac < 0.5 else b - d * (1.0 - frac)
    return a if frac < 0.5 else b


def metric_statistics(values: np.ndarray) -> dict[str, Any]:
    """Statistics of one metric over runs (:data:`STATISTICS_NOTE`): ``median``,
    ``p05``, ``p95``, ``n`` with infinite values kept, ``n_inf``, and ``finite`` (the
    same over the finite values). NaN values (not measured) are left out."""
    v = np.asarray(values, dtype=float)
    v = v[~np.isnan(v)]
    fin = v[np.isfinite(v)]

    def stats(x: np.ndarray) -> dict[str, Any]:
        if not x.size:
            return {"median": math.nan, "p05": math.nan, "p95": math.nan, "n": 0}
        return {"median": _quantile(x, 50.0), "p05": _quantile(x, 5.0),
                "p95": _quantile(x, 95.0), "n": int(x.size)}

    return {**stats(v), "n_inf": int(v.size - fin.size), "finite": stats(fin)}


def summarise(spec: SweepSpec, ds: Any) -> dict[str, Any]:
    """Per-controller statistics (:func:`metric_statistics`: median, 5th / 95th
    percentile over the successful runs, a non-converged run counted as inf, and the
    count of infinite values), the fraction of runs meeting the targets, the failures
    and the sensitivity ranking."""
    per: dict[str, Any] = {}
    meets = _meets(spec, ds)
    for c in spec.controllers:
        sub = ds.sel(controller=c)
        okm = (sub["failed"] == 0) & (sub["completed"] == 1)
        stats = {m: metric_statistics(sub[m].values[okm.values]) for m in spec.metrics}
        n = int(sub["completed"].sum())
        per[c] = {"metrics": stats, "runs": n, "failed": int(sub["failed"].sum()),
                  "target_fraction": (float(meets.sel(controller=c).sum()) / n) if n else
                  math.nan}
    first = next(iter(spec.targets))
    sens = sensitivity(spec, ds, first) if spec.sampled else {}
    ranking = {c: sorted(((k, v) for k, v in d.items()), key=lambda kv: -abs(kv[1])
                         if math.isfinite(kv[1]) else 0.0) for c, d in sens.items()}
    errors = sorted({str(e) for e in np.asarray(ds["error"].values).ravel() if str(e)})
    return {"sweep": spec.name, "kind": "sweep", "n_runs": spec.n_runs,
            "n_completed": int(ds["completed"].sum()), "n_failed": int(ds["failed"].sum()),
            "dims": {d: int(s) for d, s in zip(spec.dims, spec.shape)},
            "targets": {m: f"{op} {v}" for m, (op, v) in spec.targets.items()},
            "controllers": per, "statistics": STATISTICS_NOTE, "sensitivity_metric": first,
            "sensitivity_spearman": {c: dict(r) for c, r in ranking.items()},
            "errors": errors[:20], "spec": spec.raw,
            "metric_units": {m: _metric_unit(m) for m in spec.metrics}}


def _figures(spec: SweepSpec, ds: Any, directory: Path) -> dict[str, Path]:
    from acsr._io import atomic_path, pyplot

    plt = pyplot()
    paths: dict[str, Path] = {}
    ok = (ds["failed"] == 0) & (ds["completed"] == 1)
    # 1. distribution of each metric per controller
    ms = [m for m in spec.metrics if m != "fallback"]
    ncol = min(3, len(ms))
    nrow = math.ceil(len(ms) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.0 * nrow), squeeze=False)
    for ax, m in zip(axes.ravel(), ms):
        data = []
        labels = []
        for c in spec.controllers:
            v = ds[m].sel(controller=c).values[ok.sel(controller=c).values]
            v = v[~np.isnan(v)]
            fin = v[np.isfinite(v)]
            data.append(fin)
            # the runs whose value is infinite (never converged) cannot be drawn: their
            # share is under the controller's name, the box is of the finite ones only
            labels.append(f"{c}\n{v.size - fin.size}/{v.size} inf" if v.size > fin.size
                          else c)
        if any(d.size for d in data):
            ax.boxplot([d if d.size else [np.nan] for d in data], showfliers=True)
        ax.set_xticks(range(1, len(spec.controllers) + 1), labels, fontsize=7)
        inf_share = any("inf" in lb for lb in labels)
        ax.set_title(f"{m} [{_metric_unit(m)}]" + (" (box: finite runs)" if inf_share else
                                                    ""), fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(ms):]:
        ax.axis("off")
    fig.suptitle(f"{spec.name}: distribution per controller ({spec.n_runs} runs)")
    fig.tight_layout()
    paths["figure_distributions"] = _save(fig, directory / "metric_distributions.png",
                                          atomic_path, plt)
    # 2. fraction of runs meeting the targets, per controller (and first grid axis)
    meets = _meets(spec, ds)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    grid = [q for q in spec.grid]
    if grid:
        g = grid[0]
        other = [d for d in spec.dims if d not in ("controller", g.name)]
        frac = meets.mean(dim=other) if other else meets
        width = 0.8 / len(spec.controllers)
        x = np.arange(len(g.values))
        for j, c in enumerate(spec.controllers):
            ax.bar(x + j * width, frac.sel(controller=c).values, width, label=c)
        ax.set_xticks(x + 0.4 - width / 2, [str(v) for v in ds[g.name].values])
        ax.set_xlabel(f"{g.name} [{g.unit}]")
        ax.legend()
    else:
        frac = meets.mean(dim=[d for d in spec.dims if d != "controller"])
        ax.bar(list(spec.controllers), frac.values)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("fraction of runs")
    ax.set_title("meeting " + ", ".join(f"{m} {op} {v}" for m, (op, v) in spec.targets.items()),
                 fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    paths["figure_target_fraction"] = _save(fig, directory / "target_fraction.png",
                                            atomic_path, plt)
    # 3. sensitivity ranking of the sampled quantities
    if spec.sampled:
        metric = next(iter(spec.targets))
        sens = sensitivity(spec, ds, metric)
        names = [q.name for q in spec.sampled]
        fig, ax = plt.subplots(figsize=(6, 1.2 + 0.22 * len(names) * len(spec.controllers)))
        order = sorted(names, key=lambda n: -np.nanmax([abs(sens[c][n]) if math.isfinite(
            sens[c][n]) else 0.0 for c in spec.controllers]))
        h = 0.8 / len(spec.controllers)
        y = np.arange(len(order))
        for j, c in enumerate(spec.controllers):
            ax.barh(y + j * h, [sens[c][n] for n in order], h, label=c)
        ax.set_yticks(y + 0.4 - h / 2, order)
        ax.invert_yaxis()
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlim(-1, 1)
        ax.set_xlabel(f"Spearman rank correlation with {metric}")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, axis="x")
        fig.tight_layout()
        paths["figure_sensitivity"] = _save(fig, directory / "sensitivity.png", atomic_path,
                                            plt)
    return paths


def _save(fig, path: Path, atomic_path, plt) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return path


# ------------------------------------------------------------------ command line
def add_subcommand(sub: Any) -> None:
    """``acsr sweep SPEC.toml --out DIR [--cluster local | --scheduler ADDRESS]``."""
    p = sub.add_parser("sweep", help="run a declarative closed-loop sweep (TOML spec)",
                       description=__doc__.strip().splitlines()[0])
    p.add_argument("spec", type=Path, help="sweep spec (TOML)")
    p.add_argument("--out", type=Path, default=None,
                   help="results folder (default results/sweeps/<name>); a restart in the "
                        "same folder skips the finished runs")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--cluster", choices=["local"], default=None,
                   help="run on a dask.distributed LocalCluster (processes)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on the dask.distributed scheduler at ADDRESS")
    p.add_argument("--jobs", type=int, default=None,
                   help="worker processes (local or LocalCluster; default: the CPUs)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.set_defaults(handler=_cli)


def _cli(args: Any) -> int:
    """``acsr sweep``: a refused spec, results folder or option (:class:`SweepSpecError`),
    or a scheduler that cannot be reached, is one line on stderr, ``acsr sweep: error:
    ...``, and exit status 2 (argparse's convention for usage errors); an interrupt (Ctrl-C,
    SIGTERM) one line and status 130 (the finished runs are on disk); anything else
    propagates (a bug: its traceback)."""
    import sys

    try:
        if args.jobs is not None and args.jobs < 1:
            raise SweepSpecError(f"--jobs = {args.jobs}: an integer >= 1")
        spec = load_spec(args.spec)
        res = run(spec, args.out, n_jobs=args.jobs, cluster=args.cluster,
                  scheduler=args.scheduler, progress=not args.no_progress,
                  figures=not args.no_figures, command="acsr " + " ".join(sys.argv[1:]))
    except SweepSpecError as exc:
        print(f"acsr sweep: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (parallel_map stopped the workers)
        print("acsr sweep: interrupted; every finished run is kept in the results folder's "
              "runs/: the same command resumes", file=sys.stderr)
        return 130
    except OSError as exc:
        if args.scheduler is None or "connect" not in str(exc).lower():
            raise
        print(f"acsr sweep: error: --scheduler {args.scheduler}: {exc}", file=sys.stderr)
        return 2
    s = res.summary
    ex = s["execution"]
    print(f"sweep {s['sweep']}: {res.n_runs} runs ({res.n_computed} computed, "
          f"{res.n_reused} reused, {res.n_failed} failed) on {ex['backend']}; dims "
          + ", ".join(f"{d}={n}" for d, n in s["dims"].items()))
    if res.n_computed:
        print(f"  {ex['plant_seconds']:.1f} plant-s in {ex['wall_time_s']:.1f} s wall: "
              f"{res.throughput:.1f} plant-s/s")
    metric = s["sensitivity_metric"]
    tgt = s["targets"]
    for c, d in s["controllers"].items():
        st = d["metrics"].get(metric, {})
        print(f"  {c:8s} {metric} median {st.get('median', math.nan):.2f} "
              f"[p05 {st.get('p05', math.nan):.2f}, p95 {st.get('p95', math.nan):.2f}"
              + (f"; {st['n_inf']}/{st['n']} inf" if st.get("n_inf") else "") + "]; "
              f"meets {', '.join(f'{m} {t}' for m, t in tgt.items())}: "
              f"{100 * d['target_fraction']:.0f} %; failed {d['failed']}")
        sens = s["sensitivity_spearman"].get(c)
        if sens:
            print("           sensitivity (Spearman): "
                  + ", ".join(f"{k} {v:+.2f}" for k, v in sens.items()))
    for k, p in res.paths.items():
        print(f"  {k}: {p}")
    return 0
