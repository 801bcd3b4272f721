"""What defines a run (:class:`RunConfig`), and reading it from a TOML file.

Every parameter of a run lives in one frozen, validated dataclass tree: RunConfig, with its
:class:`~ddmr_mj.sensing.sensors.SensorConfig`, the perturbation ranges and factors, the
disturbance, and the high-level controller's weights. ``--config run.toml`` gives any of
them (``examples/run.toml`` lists every key with its default); the command line's own
options override the file. The effective configuration is written into the summary JSON
and the recording (:func:`as_dict`).

File layout: a ``[run]`` table for RunConfig's own fields, and one table per nested
dataclass, named after the field: ``[sensors]``, ``[ranges]``, ``[factors]``,
``[disturbance_config]``, ``[highlevel]`` and ``[gates]``. An unknown table or key, a value
of the wrong type or out of range is one line naming the file, the table and the key
(exit 2).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from pathlib import Path

from ddmr_mj.control import highlevel
from ddmr_mj.core.exits import UsageError
from ddmr_mj.estimation.gates import GateConfig
from ddmr_mj.model.disturbance import DisturbanceConfig
from ddmr_mj.model.ground import SURFACES
from ddmr_mj.model.perturbation import (
    PerturbationFactors,
    PerturbationRanges,
    SeedStreams,
)
from ddmr_mj.sensing.sensors import SensorConfig

LOW_LEVEL_PERIOD = 0.01
HIGH_LEVEL_PERIOD = 0.02


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """Everything that defines a closed-loop run, apart from the trajectory object.

    ``estimator``, ``controller`` (high level) and ``low_level_controller`` are names in
    their registries (:data:`ddmr_mj.estimation.ESTIMATORS`,
    :data:`ddmr_mj.control.controllers.HIGH_LEVEL`, :data:`~ddmr_mj.control.controllers.LOW_LEVEL`);
    ``model`` is the robot: None for the default, the HBE-RoboCar on the explicit tyre
    (``hbe_robocar``), a shipped robot's name, or the path
    of an MJCF (its calibration is read from beside it).
    """

    estimator: str = "ekf"
    controller: str = "lqr"
    low_level_controller: str = "lqr"
    model: str | None = None
    duration: float | None = None  # default: one lap
    perturb: bool = False
    factors: PerturbationFactors | None = None  # explicit factors (override the draw)
    disturbance: bool | None = None  # default: on when perturbed
    seed: int = 0
    sensors: SensorConfig = SensorConfig()
    ranges: PerturbationRanges = PerturbationRanges()
    disturbance_config: DisturbanceConfig = DisturbanceConfig()
    highlevel: highlevel.HighLevelConfig = highlevel.HighLevelConfig()
    gates: GateConfig = GateConfig()  # innovation gates, of the estimators that have them
    low_level_period: float = LOW_LEVEL_PERIOD
    high_level_period: float = HIGH_LEVEL_PERIOD
    low_level_pole: float = 15.0
    initial_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # (dx, dy, dtheta)
    physics_dt: float | None = None  # the physics step (s); None: the MJCF's own
    surface: str = "model"  # the floor under the simulated robot (ddmr_mj.model.ground)
    gyro_calibration: bool = False  # the gyro's scale from a spin before the run (gyrocal)

    def __post_init__(self) -> None:
        from ddmr_mj.control.controllers import HIGH_LEVEL, LOW_LEVEL
        from ddmr_mj.estimation import ESTIMATORS

        for registry, name in ((ESTIMATORS, self.estimator), (HIGH_LEVEL, self.controller),
                               (LOW_LEVEL, self.low_level_controller)):
            registry[name]
        for name in ("low_level_period", "high_level_period"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        if self.duration is not None:
            if not (math.isfinite(self.duration) and self.duration > 0):
                raise ValueError(f"duration must be a positive number of seconds, "
                                 f"got {self.duration}")
            steps = self.duration / self.high_level_period
            if not steps <= 1e12:  # before round(): an infinite count would overflow
                raise ValueError(f"duration {self.duration:g} s is {steps:.3g} control "
                                 "periods: far beyond any run; shorten it")
            if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
                raise ValueError(
                    f"duration {self.duration} s is not a whole number of "
                    f"{self.high_level_period * 1e3:g} ms control periods (the run would be "
                    f"{round(steps) * self.high_level_period:.6g} s)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        dt = self.physics_dt
        if dt is not None and (isinstance(dt, bool) or not isinstance(dt, (int, float))
                               or not (math.isfinite(dt) and 0 < dt <= self.low_level_period)):
            raise ValueError(f"physics_dt must be a step in seconds, > 0 and at most the "
                             f"low-level period, got {self.physics_dt!r}")
        if not (math.isfinite(self.low_level_pole) and self.low_level_pole > 0):
            raise ValueError(f"low_level_pole must be positive, got {self.low_level_pole}")
        if self.surface not in SURFACES:
            raise ValueError(f"unknown surface {self.surface!r}; known: {', '.join(SURFACES)}")
        if len(self.initial_offset) != 3 or not all(math.isfinite(v)
                                                    for v in self.initial_offset):
            raise ValueError("initial_offset must be three finite numbers (dx, dy, dtheta)")

    @property
    def disturbed(self) -> bool:
        return self.perturb if self.disturbance is None else self.disturbance

    def robot_factors(self) -> PerturbationFactors:
        """The factors of this run: explicit, else drawn from the seed if perturbed."""
        from ddmr_mj.model import ground

        if self.factors is not None:
            return ground.on(self.surface, self.factors)
        if not self.perturb:
            return ground.on(self.surface, PerturbationFactors())
        rng = SeedStreams.from_seed(self.seed).perturbation
        drawn = ground.on(self.surface, self.ranges.draw(rng))
        return self.ranges.draw_ground(rng, drawn)


def as_dict(config: RunConfig) -> dict:
    """The configuration as plain JSON values (tables for the nested dataclasses)."""
    def plain(v):
        if dataclasses.is_dataclass(v):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        return v

    return plain(config)


# ------------------------------------------------------------------ IMU options









#: The ideal IMU and the paper's three uncertainty ranges (the defaults are the MPU-6050
#: and the extended uncertainty): what experiments/archive/step_consistency.py runs, and the
#: studies of CHANGELOG.md that were measured so; ``RunConfig(**IDEAL_IMU_PAPER_RANGES)``.
IDEAL_IMU_PAPER_RANGES = {"sensors": SensorConfig.profile("ideal"),
                          "ranges": PerturbationRanges.paper()}











# ------------------------------------------------------------------------------- TOML

def to_toml(config: dict) -> str:
    """A configuration dict (:func:`as_dict`) as the TOML file that gives it."""
    def value(v):
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    top = [f"{k} = {value(v)}" for k, v in config.items()
           if not isinstance(v, dict) and v is not None]
    out = "[run]\n" + "".join(line + "\n" for line in top)
    for k, v in config.items():
        if isinstance(v, dict):
            out += f"\n[{k}]\n" + "".join(f"{kk} = {value(vv)}\n" for kk, vv in v.items()
                                           if vv is not None)
    return out


def _nested(cls) -> dict[str, type]:
    """RunConfig's fields that are dataclasses: table name -> class."""
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls):
        inner = [t for t in _options(hints[f.name]) if dataclasses.is_dataclass(t)]
        if inner:
            out[f.name] = inner[0]
    return out


def _options(hint) -> tuple:
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        return tuple(t for t in typing.get_args(hint) if t is not type(None))
    return (hint,)


def _value(value, hint, where: str):
    """``value`` read from TOML, checked against the field's type ``hint``."""
    for t in _options(hint):
        origin = typing.get_origin(t)
        if t is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if t in (int, str, bool) and type(value) is t:
            return value
        if origin is tuple and isinstance(value, list):
            args = typing.get_args(t)
            if (len(value) == len(args) or args[-1:] == (Ellipsis,)) and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                return tuple(float(v) for v in value)
    names = " or ".join({float: "a number", int: "an integer", str: "a string",
                         bool: "true or false"}.get(t, "a list of numbers" if
                                                    typing.get_args(t)[-1:] == (Ellipsis,)
                                                    else f"a list of {len(typing.get_args(t))}"
                                                    " numbers") for t in _options(hint))
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:60] + f"... ({len(value)} entries)" if isinstance(value, list) \
            else shown[:60] + "..."
    raise UsageError(f"{where}: expected {names}, got {shown}")


def _build(cls, table: dict, where: str, base=None, exclude=()):
    if not isinstance(table, dict):
        raise UsageError(f"{where} must be a table")
    hints = typing.get_type_hints(cls)
    known = [f.name for f in dataclasses.fields(cls) if f.name in hints and f.name not in exclude]
    values = {}
    for key, value in table.items():
        if key not in known:
            raise UsageError(f"{where}: unknown key {key!r}; known: {', '.join(known)}")
        values[key] = _value(value, hints[key], f"{where} {key}")
    try:
        return (dataclasses.replace(base, **values) if base is not None else cls(**values))
    except ValueError as exc:
        raise UsageError(f"{where}: {exc}") from None


def from_toml(path: Path | str, base: RunConfig = RunConfig()) -> RunConfig:
    """A RunConfig from ``base`` with the values of the TOML file ``path``."""
    path = Path(path)
    from ddmr_mj.core.files import read_input_text
    from ddmr_mj.core.resources import missing_hint

    text = read_input_text(path, "config file", missing="not found" + missing_hint(path))
    try:
        doc = tomllib.loads(text)
    except RecursionError:
        raise UsageError(f"config file {path} is not valid TOML: nested too deeply") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"config file {path} is not valid TOML: {exc}") from None
    return from_dict(doc, str(path), base)


def from_dict(doc: dict, where: str = "config", base: RunConfig = RunConfig()) -> RunConfig:
    nested = _nested(RunConfig)
    tables = ["run", *nested]
    for name in doc:
        if name not in tables:
            raise UsageError(f"{where}: unknown table [{name}]; known: "
                             f"{', '.join('[' + t + ']' for t in tables)}")
    parts = {}
    for name, cls in nested.items():
        if name in doc:
            current = getattr(base, name)
            parts[name] = _build(cls, doc[name], f"{where} [{name}]", current)
    run_table = dict(doc.get("run", {}))
    clash = set(run_table) & set(nested)
    if clash:
        raise UsageError(f"{where} [run]: {sorted(clash)[0]} is a table of its own, "
                         f"[{sorted(clash)[0]}]")
    merged = _build(RunConfig, run_table, f"{where} [run]", base, exclude=nested)
    try:
        return dataclasses.replace(merged, **parts)
    except ValueError as exc:
        raise UsageError(f"{where}: {exc}") from None
