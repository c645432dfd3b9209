"""A campaign file, read and checked into a :class:`Campaign` (no ROS import).

Keys (paths relative to the campaign file)::

    params_file: microsat.yaml      # the node's parameter file (default: built-in defaults)
    commands: wheels.yaml           # a schedule as propagate takes it (YAML or CSV; optional)
    duration: 60.0                  # [s] of simulation time per run
    runs: 100
    seed: 2026                      # campaign seed (integer >= 0)
    dispersions:                    # applied in this order
      - {parameter: inertia, distribution: normal, sigma: 0.02, relative: true}
      - {parameter: initial_angular_velocity, distribution: normal, sigma: [0.01, 0.01, 0.01]}
      - {parameter: initial_orientation, distribution: random_rotation, max_angle: 0.1}
      - {parameter: commands.scale, distribution: uniform, low: -0.05, high: 0.05}
      - {parameter: commands.time, distribution: uniform, low: -0.01, high: 0.01}
    faults:                         # optional (issue 23): drawn after the dispersions
      - {device: [rw_a, rw_b, rw_c, rw_d], mode: seized, value: [5.0],
         time: {distribution: uniform, low: 60, high: 300}}
      - {device: imu.gyro, mode: bias, time: 100.0,
         value: [{distribution: normal, mean: 0.0, sigma: 0.001}, 0.0, 0.0]}
    # optional: target_orientation [x, y, z, w], sample_rate [Hz], propagator
    # auto|simulator|compiled, batch_size, max_redraws, sensor_seeds random|fixed,
    # trajectories true|false

A fault entry's ``device`` is a device name or a list drawn from uniformly; ``time`` [s
from the start] and each number of ``value`` are a number, ``{distribution: uniform, low,
high}`` or ``{distribution: normal, mean, sigma}``; ``mode`` is fixed (an unquoted
``off`` is ``off``). Each is checked against the nominal configuration (``faults.check``
with the ends of each range); a drawn fault the run's schedule check refuses (a normal
tail outside the mode's range, a negative time) is drawn again, as any refused draw.

A bad file is a :class:`CampaignError`: one line naming the file and the key.
"""

from __future__ import annotations

import difflib
import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import (
    SPECS,
    ConfigError,
    SimConfig,
    build_config,
    default_values,
    load_params_file,
    named_specs,
)
from ..core import quaternion as quat
from ..core.checks import shown
from ..files import input_problem

KEYS = ("params_file", "commands", "duration", "runs", "seed", "dispersions",
        "target_orientation", "sample_rate", "propagator", "batch_size", "max_redraws",
        "sensor_seeds", "trajectories", "faults")
REQUIRED = ("duration", "runs", "seed")
DISPERSION_KEYS = ("parameter", "distribution", "sigma", "low", "high", "relative",
                   "max_angle")
DISTRIBUTIONS = ("normal", "uniform", "random_rotation")
FAULT_KEYS = ("device", "mode", "value", "time")
MAX_FAULTS = 64  # entries of a faults block
MAX_TIME_S = 2**31 - 1  # as schedule.MAX_TIME_S
PROPAGATORS = ("auto", "simulator", "compiled")
SCALE = "commands.scale"  # one factor per run on every force, torque and wheel effort
TIME = "commands.time"    # one offset [s] per command, kept on integer ns
# Parameters a dispersion may not touch: the grid (the sample period and the run's length
# in steps follow it), frames, names and seeds (sensor_seeds draws those).
FIXED = ("physics_rate", "publish_rate", "clock_rate", "start_time", "real_time_factor",
         "command_timeout", "max_catch_up")
MAX_RUNS = 10**7
MAX_STEPS = 10**10  # physics steps of a run
MAX_SAMPLE_STEPS = MAX_STEPS  # physics steps between two samples
DEFAULT_SAMPLE_HZ = 10.0
DEFAULT_MAX_REDRAWS = 100


class CampaignError(ValueError):
    """A campaign file that cannot be used: one line naming the file and the key."""


@dataclass(frozen=True)
class Dispersion:
    """One dispersion: ``parameter`` drawn as ``nominal + offset`` (``nominal * (1 +
    offset)`` when ``relative``); normal: offset ~ N(0, sigma), uniform: offset ~ U(low,
    high), per component; random_rotation: the nominal attitude turned about a uniformly
    random body axis by an angle uniform in [0, max_angle] [rad]."""

    parameter: str
    distribution: str
    sigma: tuple[float, ...] = ()
    low: tuple[float, ...] = ()
    high: tuple[float, ...] = ()
    relative: bool = False
    max_angle: float = 0.0


@dataclass(frozen=True)
class Drawn:
    """A number of a fault entry: ``fixed`` (``a``), ``uniform`` on [``a``, ``b``] or
    ``normal`` with mean ``a`` and sigma ``b``."""

    distribution: str
    a: float
    b: float = 0.0

    @property
    def ends(self) -> tuple[float, float]:
        """The values a check at load tries: the range's ends (the mean for normal)."""
        return (self.a, self.b) if self.distribution == "uniform" else (self.a, self.a)


@dataclass(frozen=True)
class FaultEntry:
    """One entry of a campaign's ``faults`` block: a device drawn from ``devices``
    (uniformly), ``mode``, ``value`` (each number :class:`Drawn`) from ``time`` [s]."""

    devices: tuple[str, ...]
    mode: str
    value: tuple[Drawn, ...]
    time: Drawn


@dataclass(frozen=True)
class Campaign:
    """A resolved campaign: the base parameter values (flat names), the nominal schedule
    (``schedule``: rows of :func:`schedule_rows`), the dispersions and the options. Holds
    no path a worker would need: it is shipped to Dask workers as it is."""

    name: str
    values: dict[str, Any]
    schedule: tuple[tuple, ...]
    duration_s: float
    runs: int
    seed: int
    dispersions: tuple[Dispersion, ...]
    target_q_NB: quat.Quat | None
    sample_steps: int  # physics steps between two metric samples
    propagator: str
    batch_size: int | None
    max_redraws: int
    sensor_seeds: str
    trajectories: bool
    n_steps: int
    resolved: dict[str, Any] = field(default_factory=dict)  # what campaign.yaml holds
    faults: tuple[FaultEntry, ...] = ()

    @property
    def nominal(self) -> SimConfig:
        """The undispersed configuration."""
        return build_config(self.values)


def _sha256(path: str) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def _number(where: str, v: Any, lo: float = -math.inf, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CampaignError(f"{where} must be a finite number, got {shown(v)}")
    if v < lo or (positive and v <= 0):
        raise CampaignError(f"{where} must be {'> 0' if positive else f'>= {lo:g}'}, "
                            f"got {shown(v)}")
    return float(v)


def _integer(where: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise CampaignError(f"{where} must be an integer in [{lo}, {hi}], got {shown(v)}")
    return v


def _numbers(where: str, v: Any, n: int) -> tuple[float, ...]:
    """A scalar (the same for every component) or a list of ``n`` numbers."""
    if isinstance(v, (list, tuple)):
        if len(v) != n:
            raise CampaignError(f"{where} must be one number or {n} numbers, got "
                                f"{len(v)}: {shown(v)}")
        return tuple(_number(f"{where}[{k}]", x) for k, x in enumerate(v))
    return (_number(where, v),) * n


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def nominal_size(values: Mapping[str, Any], name: str) -> int:
    """Number of components of a dispersible parameter (1 for a scalar)."""
    v = values[name]
    return len(v) if isinstance(v, (list, tuple)) else 1


def _check_parameter(where: str, name: Any, values: Mapping[str, Any]) -> str:
    if not isinstance(name, str) or not name:
        raise CampaignError(f"{where}.parameter must be a parameter name, got {shown(name)}")
    if name in (SCALE, TIME):
        return name
    known = [*SPECS, *(s.name for s in named_specs(values))]
    if name not in known:
        close = difflib.get_close_matches(name, [*known, SCALE, TIME], n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise CampaignError(f"{where}.parameter: unknown parameter {shown(name)}{hint}")
    v = values.get(name)
    if name in FIXED or name.endswith(".seed") or name.endswith(".rate"):
        raise CampaignError(f"{where}.parameter: {name!r} cannot be dispersed (the grid, "
                            "rates and seeds are fixed; sensor seeds: key sensor_seeds)")
    if v is None:
        raise CampaignError(f"{where}.parameter: {name!r} has no value in the parameter "
                            "file (it follows other parameters): set it there to disperse it")
    ok = _is_number(v) or (isinstance(v, (list, tuple)) and v and all(map(_is_number, v)))
    if not ok:
        raise CampaignError(f"{where}.parameter: {name!r} is not numeric ({shown(v)})")
    return name


def _dispersion(where: str, d: Any, values: Mapping[str, Any]) -> Dispersion:
    if not isinstance(d, Mapping):
        raise CampaignError(f"{where} must be a mapping {{parameter, distribution, ...}}, "
                            f"got {shown(d)}")
    if unknown := [k for k in d if k not in DISPERSION_KEYS]:
        raise CampaignError(f"{where}: unknown key {shown(unknown[0])} (known: "
                            f"{', '.join(DISPERSION_KEYS)})")
    name = _check_parameter(where, d.get("parameter"), values)
    dist = d.get("distribution")
    if dist not in DISTRIBUTIONS:
        raise CampaignError(f"{where}.distribution must be one of {', '.join(DISTRIBUTIONS)}"
                            f", got {shown(dist)}")
    relative = d.get("relative", False)
    if not isinstance(relative, bool):
        raise CampaignError(f"{where}.relative must be true or false, got {shown(relative)}")
    needs = {"normal": ("sigma",), "uniform": ("low", "high"),
             "random_rotation": ("max_angle",)}[dist]
    for key in ("sigma", "low", "high", "max_angle"):
        if key in d and key not in needs:
            raise CampaignError(f"{where}.{key}: not a key of distribution {dist!r} (it takes "
                                f"{', '.join(needs)})")
        if key in needs and key not in d:
            raise CampaignError(f"{where}.{key} is required for distribution {dist!r}")
    if (name == "initial_orientation") != (dist == "random_rotation"):
        raise CampaignError(f"{where}.distribution: initial_orientation takes random_rotation "
                            "and random_rotation only initial_orientation")
    if dist == "random_rotation":
        if relative:
            raise CampaignError(f"{where}.relative: not for random_rotation")
        angle = _number(f"{where}.max_angle", d["max_angle"], lo=0.0)
        if angle > math.pi:
            raise CampaignError(f"{where}.max_angle must be at most pi rad, got {angle!r}")
        return Dispersion(name, dist, max_angle=angle)
    if name == TIME and relative:
        raise CampaignError(f"{where}.relative: commands.time offsets are absolute [s]")
    n = 1 if name in (SCALE, TIME) else nominal_size(values, name)
    if dist == "normal":
        sigma = _numbers(f"{where}.sigma", d["sigma"], n)
        if any(s < 0 for s in sigma):
            raise CampaignError(f"{where}.sigma must be >= 0, got {shown(d['sigma'])}")
        return Dispersion(name, dist, sigma=sigma, relative=relative)
    low = _numbers(f"{where}.low", d["low"], n)
    high = _numbers(f"{where}.high", d["high"], n)
    if any(lo > hi for lo, hi in zip(low, high, strict=True)):
        raise CampaignError(f"{where}: low must not exceed high ({shown(d['low'])} > "
                            f"{shown(d['high'])})")
    return Dispersion(name, dist, low=low, high=high, relative=relative)


def _drawn(where: str, v: Any) -> Drawn:
    """A number, or ``{distribution: uniform, low, high}`` / ``{distribution: normal,
    mean, sigma}``."""
    if not isinstance(v, Mapping):
        return Drawn("fixed", _number(where, v))
    dist = v.get("distribution")
    keys = {"uniform": ("low", "high"), "normal": ("mean", "sigma")}
    if dist not in keys:
        raise CampaignError(f"{where}.distribution must be uniform or normal, got "
                            f"{shown(dist)} (or give a number)")
    if unknown := [k for k in v if k not in ("distribution", *keys[dist])]:
        raise CampaignError(f"{where}: unknown key {shown(unknown[0])} (distribution {dist} "
                            f"takes {', '.join(keys[dist])})")
    for k in keys[dist]:
        if k not in v:
            raise CampaignError(f"{where}.{k} is required for distribution {dist!r}")
    a = _number(f"{where}.{keys[dist][0]}", v[keys[dist][0]])
    b = _number(f"{where}.{keys[dist][1]}", v[keys[dist][1]], lo=0.0 if dist == "normal"
                else -math.inf)
    if dist == "uniform" and a > b:
        raise CampaignError(f"{where}: low must not exceed high ({a!r} > {b!r})")
    return Drawn(dist, a, b)


def _fault_entry(where: str, e: Any, config: SimConfig) -> FaultEntry:
    from .. import faults

    if not isinstance(e, Mapping):
        raise CampaignError(f"{where} must be a mapping {{device, mode, value, time}}, got "
                            f"{shown(e)}")
    if unknown := [k for k in e if k not in FAULT_KEYS]:
        raise CampaignError(f"{where}: unknown key {shown(unknown[0])} (known: "
                            f"{', '.join(FAULT_KEYS)})")
    for key in ("device", "mode", "time"):
        if key not in e:
            raise CampaignError(f"{where}.{key} is required")
    dev = e["device"]
    devices = tuple(dev) if isinstance(dev, list) else (dev,)
    if not devices or not all(isinstance(d, str) and d for d in devices):
        raise CampaignError(f"{where}.device must be a device name or a non-empty list of "
                            f"names, got {shown(dev)}")
    if len(set(devices)) != len(devices):
        raise CampaignError(f"{where}.device: a name appears twice in {shown(dev)}")
    try:
        mode = faults.mode_name(e["mode"])
    except faults.FaultError as exc:
        raise CampaignError(f"{where}.{exc}") from None
    raw = e.get("value", [])
    if not isinstance(raw, list):
        raise CampaignError(f"{where}.value must be a list (each a number or a "
                            f"distribution), got {shown(raw)}")
    value = tuple(_drawn(f"{where}.value[{k}]", v) for k, v in enumerate(raw))
    time = _drawn(f"{where}.time", e["time"])
    if min(time.ends) < 0:
        raise CampaignError(f"{where}.time must be >= 0 s (from the run's start), got "
                            f"{shown(e['time'])}")
    if max(time.ends) > MAX_TIME_S:
        raise CampaignError(f"{where}.time must be at most {MAX_TIME_S} s, got "
                            f"{shown(e['time'])}")
    for d in devices:
        for end in (0, 1):
            try:
                faults.check(config, d, mode, [v.ends[end] for v in value])
            except faults.FaultError as exc:
                raise CampaignError(f"{where}: {exc}") from None
    return FaultEntry(devices, mode, value, time)


def schedule_rows(path: str, config: SimConfig) -> tuple[tuple, ...]:
    """The nominal schedule, checked as propagate checks it, in file order: ``("w", t_ns,
    topic, frame_id, force, torque)``, ``("m", t_ns, topic, names, efforts)`` (wheels),
    ``("q", t_ns, topic, names, dipoles)`` (magnetorquers) and ``("f", t_ns, device, mode,
    value)`` (faults) rows."""
    from ..offline import PropagateError, check_schedule
    from ..schedule import (
        ScheduledFault,
        ScheduledMagnetorquerCommand,
        ScheduledWheelCommand,
        ScheduleError,
        load_schedule,
    )

    try:
        check_schedule(config, path)
        entries = load_schedule(path)
    except (PropagateError, ScheduleError) as exc:
        raise CampaignError(f"commands: {exc}") from None
    rows = []
    for e in entries:
        if isinstance(e, ScheduledFault):
            from ..faults import check

            f = check(config, e.device, e.mode, e.value)  # checked by check_schedule
            rows.append(("f", e.t_ns, f.device, f.mode, f.value))
        elif isinstance(e, ScheduledWheelCommand):
            rows.append(("m", e.t_ns, e.topic, tuple(e.names), tuple(e.efforts)))
        elif isinstance(e, ScheduledMagnetorquerCommand):
            rows.append(("q", e.t_ns, e.topic, tuple(e.names), tuple(e.dipoles)))
        else:
            rows.append(("w", e.t_ns, e.topic, e.frame_id, tuple(e.force), tuple(e.torque)))
    return tuple(rows)


def load_campaign(path: str, runs: int | None = None, propagator: str | None = None,
                  batch_size: int | None = None) -> Campaign:
    """Read and check campaign file ``path`` (command-line values override its keys)."""
    import yaml

    from ..yaml_safe import safe_load

    where = shown(path)
    try:
        with open(path, encoding="utf-8") as fh:
            doc = safe_load(fh)
    except OSError as exc:
        raise CampaignError(f"{where}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise CampaignError(f"{where}: not valid YAML: {str(exc).splitlines()[0]}") from None
    try:
        return _resolve(path, doc, runs, propagator, batch_size)
    except CampaignError as exc:
        raise CampaignError(f"{where}: {exc}") from None


def _resolve(path: str, doc: Any, runs_override: int | None, prop_override: str | None,
             batch_override: int | None) -> Campaign:
    if not isinstance(doc, Mapping):
        raise CampaignError("expected a mapping of campaign keys at the top level")
    if unknown := [k for k in doc if k not in KEYS]:
        close = difflib.get_close_matches(str(unknown[0]), KEYS, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise CampaignError(f"unknown key {shown(unknown[0])}{hint}")
    for key in REQUIRED:
        if key not in doc:
            raise CampaignError(f"key {key!r} is required")
    base = Path(path).resolve().parent
    resolved: dict[str, Any] = {}

    def _path(key: str) -> str | None:
        v = doc.get(key)
        if v is None:
            return None
        if not isinstance(v, str) or not v:
            raise CampaignError(f"{key} must be a file name, got {shown(v)}")
        p = (base / v).resolve()
        if (why := input_problem(p)) is not None:  # a directory, /dev/zero, a FIFO, ...
            raise CampaignError(f"{key}: {shown(str(p))}: {why}")
        resolved[key] = str(p)
        resolved[f"{key}_sha256"] = _sha256(str(p))
        return str(p)

    params = _path("params_file")
    try:
        values = load_params_file(params) if params else default_values()
        nominal = build_config(values)
    except ConfigError as exc:
        raise CampaignError(f"params_file: {exc}") from None
    commands = _path("commands")
    rows = schedule_rows(commands, nominal) if commands else ()
    duration = _number("duration", doc["duration"], positive=True)
    n_steps = round(duration * 1e9) // nominal.step_ns
    if not 1 <= n_steps <= MAX_STEPS:
        raise CampaignError(f"duration: {duration!r} s is {n_steps} physics steps at "
                            f"{nominal.physics_rate:g} Hz (1 ... 1e10)")
    runs = _integer("runs", doc["runs"] if runs_override is None else runs_override,
                    1, MAX_RUNS)
    seed = _integer("seed", doc["seed"], 0, 2**128)
    disp = doc.get("dispersions", [])
    if not isinstance(disp, list):
        raise CampaignError(f"dispersions must be a list, got {shown(disp)}")
    dispersions = tuple(_dispersion(f"dispersions[{k}]", d, values)
                        for k, d in enumerate(disp))
    if (SCALE in (d.parameter for d in dispersions)
            or TIME in (d.parameter for d in dispersions)) and not rows:
        raise CampaignError("dispersions: commands.scale / commands.time need a 'commands' "
                            "schedule")
    names = [d.parameter for d in dispersions]
    if dup := sorted({n for n in names if names.count(n) > 1}):
        raise CampaignError(f"dispersions: {dup[0]!r} is dispersed twice")
    fault_doc = doc.get("faults", [])
    if not isinstance(fault_doc, list):
        raise CampaignError(f"faults must be a list of entries, got {shown(fault_doc)}")
    if len(fault_doc) > MAX_FAULTS:
        raise CampaignError(f"faults: {len(fault_doc)} entries, at most {MAX_FAULTS}")
    fault_entries = tuple(_fault_entry(f"faults[{k}]", e, nominal)
                          for k, e in enumerate(fault_doc))
    target = doc.get("target_orientation")
    target_q = None
    if target is not None:
        xyzw = _numbers("target_orientation", target, 4) if isinstance(target, list) else None
        if xyzw is None:
            raise CampaignError(f"target_orientation must be [x, y, z, w], got {shown(target)}")
        try:
            target_q = quat.normalize(quat.from_xyzw(xyzw))
        except quat.QuaternionError as exc:
            raise CampaignError(f"target_orientation: {exc}") from None
    rate = doc.get("sample_rate")
    pub_ns = nominal.step_ns * nominal.steps_per_publish
    if rate is None:
        ratio = nominal.publish_rate / DEFAULT_SAMPLE_HZ
        k = round(ratio) if abs(ratio - round(ratio)) < 1e-9 and ratio >= 1 else 1
        sample_steps = k * nominal.steps_per_publish
    else:
        rate = _number("sample_rate", rate, positive=True)
        period_ns = 1e9 / rate
        k = period_ns / pub_ns
        if not k * nominal.steps_per_publish <= MAX_SAMPLE_STEPS:  # inf for 1e-300 Hz
            raise CampaignError(f"sample_rate: {rate:g} Hz is below one sample in "
                                f"{MAX_SAMPLE_STEPS:g} physics steps ("
                                f"{nominal.physics_rate / MAX_SAMPLE_STEPS:g} Hz)")
        if abs(k - round(k)) > 1e-9 or round(k) < 1:
            raise CampaignError(f"sample_rate: {rate:g} Hz: publish_rate / sample_rate "
                                f"({nominal.publish_rate:g} / {rate:g}) must be a whole number")
        sample_steps = round(k) * nominal.steps_per_publish
    prop = doc.get("propagator", "auto") if prop_override is None else prop_override
    if prop not in PROPAGATORS:
        raise CampaignError(f"propagator must be one of {', '.join(PROPAGATORS)}, got "
                            f"{shown(prop)}")
    bs = doc.get("batch_size") if batch_override is None else batch_override
    if bs is not None:
        bs = _integer("batch_size", bs, 1, MAX_RUNS)
    redraws = _integer("max_redraws", doc.get("max_redraws", DEFAULT_MAX_REDRAWS), 0, 10**6)
    seeds = doc.get("sensor_seeds", "random")
    if seeds not in ("random", "fixed"):
        raise CampaignError(f"sensor_seeds must be random or fixed, got {shown(seeds)}")
    traj = doc.get("trajectories", False)
    if not isinstance(traj, bool):
        raise CampaignError(f"trajectories must be true or false, got {shown(traj)}")
    resolved.update({
        "duration": duration, "seed": seed, "dispersions": disp,
        "target_orientation": list(target) if target is not None else None,
        "sample_steps": sample_steps, "propagator": prop, "max_redraws": redraws,
        "sensor_seeds": seeds, "trajectories": traj,
    })
    if fault_entries:  # (absent without: a campaign.yaml of before issue 23 still resumes)
        resolved["faults"] = fault_doc
    return Campaign(name=Path(path).stem, values=values, schedule=rows, duration_s=duration,
                    runs=runs, seed=seed, dispersions=dispersions, target_q_NB=target_q,
                    sample_steps=sample_steps, propagator=prop, batch_size=bs,
                    max_redraws=redraws, sensor_seeds=seeds, trajectories=traj,
                    n_steps=n_steps, resolved=resolved, faults=fault_entries)


def same_campaign(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    """The keys in which two resolved campaigns differ (``runs`` and ``batch_size`` may:
    a run's result depends on neither)."""
    keys = sorted(set(a) | set(b))
    return [k for k in keys if k not in ("runs", "batch_size") and a.get(k) != b.get(k)]


