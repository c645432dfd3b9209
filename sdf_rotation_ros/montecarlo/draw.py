"""Run ``i``'s dispersed configuration and commands, from the campaign seed and ``i`` alone.

Run ``i`` draws from ``SeedSequence(seed, spawn_key=(i,))``: the ``i``-th child of
``SeedSequence(seed).spawn(n)`` for any ``n > i``, so a run gives the same draw wherever
and in whatever order it runs. Within a run the draws come in a fixed order: the
dispersions in the file's order, then the sensor seeds (unless ``sensor_seeds: fixed``),
then the command scale and the per-command time offsets, then the ``faults`` entries in
the file's order (each: its device when drawn from a list, its time, then each dispersed
number of its value; a fixed one draws nothing, so a campaign without faults draws as
before). The drawn faults join the run's schedule as fault rows (after the commands of the
same time), so ``--export-run`` writes them and ``propagate`` replays them. A draw the
validator refuses (``build_config``, or the schedule check propagate makes: a drawn fault
out of its mode's range included) is drawn again from the same stream, at most
``max_redraws`` times; the redraws are counted in the run's row.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from decimal import Decimal
from typing import Any

import numpy as np

from ..config import (
    IMUS_PREFIX,
    MAGNETOMETERS_PREFIX,
    SUN_SENSORS_PREFIX,
    TRACKERS_PREFIX,
    ConfigError,
    SimConfig,
    build_config,
)
from ..core import quaternion as quat
from .campaign import SCALE, TIME, Campaign, CampaignError, Dispersion, Drawn

SEED_RANGE = 2**31  # sensor seeds drawn in [0, 2^31)


class DrawError(CampaignError):
    """No valid draw for a run within ``max_redraws``: the campaign fails."""


@dataclass(frozen=True)
class RunDraw:
    """One run's inputs: flat parameter values, their config, the schedule file's text
    (propagate's YAML), the parsed commands, the dispersed values (row columns) and the
    number of refused draws before this one."""

    index: int
    values: dict[str, Any]
    config: SimConfig
    commands_yaml: str
    commands: Sequence  # schedule.Command table
    wheel_commands: Sequence
    dispersed: dict[str, float]
    redraws: int


def run_seed_sequence(seed: int, index: int) -> np.random.SeedSequence:
    """Run ``index``'s seed sequence: ``SeedSequence(seed).spawn(n)[index]``."""
    return np.random.SeedSequence(seed, spawn_key=(index,))


def run_rng(seed: int, index: int) -> np.random.Generator:
    """Run ``index``'s random stream."""
    return np.random.default_rng(run_seed_sequence(seed, index))


def _offsets(d: Dispersion, rng: np.random.Generator, n: int) -> np.ndarray:
    if d.distribution == "normal":
        return rng.standard_normal(n) * np.asarray(d.sigma)
    return rng.uniform(np.asarray(d.low), np.asarray(d.high), n) if n else np.zeros(0)


def _apply(nominal: np.ndarray, off: np.ndarray, relative: bool) -> np.ndarray:
    return nominal * (1.0 + off) if relative else nominal + off


UPPER = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  # the 6 unique inertia entries


def _inertia(d: Dispersion, nominal: Sequence[float], rng: np.random.Generator
             ) -> list[float]:
    """The 6 unique entries (xx, yy, zz, xy, xz, yz) dispersed, mirrored: symmetric."""
    m = np.asarray(nominal, dtype=float).reshape(3, 3)
    idx = [3 * r + c for r, c in UPPER]
    sub = Dispersion(d.parameter, d.distribution, tuple(d.sigma[k] for k in idx) if d.sigma
                     else (), tuple(d.low[k] for k in idx) if d.low else (),
                     tuple(d.high[k] for k in idx) if d.high else (), d.relative)
    vals = _apply(np.array([m[r, c] for r, c in UPPER]), _offsets(sub, rng, 6), d.relative)
    out = np.empty((3, 3))
    for (r, c), v in zip(UPPER, vals, strict=True):
        out[r, c] = out[c, r] = v
    return [float(x) for x in out.ravel()]


def random_rotation(rng: np.random.Generator, max_angle: float) -> tuple[quat.Quat, float]:
    """A rotation (w, x, y, z) about a uniformly random axis by an angle uniform in
    [0, max_angle] [rad]; and that angle."""
    axis = rng.standard_normal(3)
    while not np.linalg.norm(axis) > 1e-12:
        axis = rng.standard_normal(3)
    angle = float(rng.uniform(0.0, max_angle))
    return quat.from_axis_angle(axis.tolist(), angle), angle


def _draw_once(c: Campaign, rng: np.random.Generator
               ) -> tuple[dict[str, Any], tuple[tuple, ...], dict[str, float]]:
    values = dict(c.values)
    dispersed: dict[str, float] = {}
    scale, times = 1.0, None
    for d in c.dispersions:
        name = d.parameter
        if name == SCALE:
            scale = float(_apply(np.ones(1), _offsets(d, rng, 1), d.relative)[0])
            dispersed[SCALE] = scale
        elif name == TIME:
            off = _offsets(Dispersion(name, d.distribution, d.sigma * len(c.schedule),
                                      d.low * len(c.schedule), d.high * len(c.schedule)),
                           rng, len(c.schedule))
            times = [round(float(x) * 1e9) for x in off]
            dispersed["commands.time.max_abs_s"] = max((abs(t) for t in times), default=0) / 1e9
        elif d.distribution == "random_rotation":
            dq, angle = random_rotation(rng, d.max_angle)
            q0 = quat.normalize(quat.from_xyzw(values[name]))
            xyzw = [float(x) for x in quat.to_xyzw(quat.multiply(q0, dq))]
            values[name] = xyzw
            dispersed[f"{name}.angle_rad"] = angle
            for k, x in enumerate(xyzw):
                dispersed[f"{name}[{k}]"] = x
        elif name == "inertia":
            values[name] = _inertia(d, values[name], rng)
            for k, x in enumerate(values[name]):
                dispersed[f"inertia[{k}]"] = x
        else:
            nom = values[name]
            scalar = not isinstance(nom, (list, tuple))
            arr = np.atleast_1d(np.asarray(nom, dtype=float))
            new = [float(x) for x in _apply(arr, _offsets(d, rng, arr.size), d.relative)]
            values[name] = new[0] if scalar else new
            if scalar:
                dispersed[name] = new[0]
            else:
                for k, x in enumerate(new):
                    dispersed[f"{name}[{k}]"] = x
    if c.sensor_seeds == "random":
        for prefix, list_name in ((IMUS_PREFIX, "imu_names"),
                                  (TRACKERS_PREFIX, "star_tracker_names"),
                                  (MAGNETOMETERS_PREFIX, "magnetometer_names"),
                                  (SUN_SENSORS_PREFIX, "sun_sensor_names")):
            names = list(values.get(list_name) or [])
            if names:
                seeds = rng.choice(SEED_RANGE, size=len(names), replace=False)
                for n, s in zip(names, seeds, strict=True):
                    values[f"{prefix}.{n}.seed"] = int(s)
                    dispersed[f"{prefix}.{n}.seed"] = int(s)
    rows = c.schedule
    if scale != 1.0 or times is not None:
        rows = _scaled(rows, scale, times)
    if c.faults:
        drawn = []
        for k, e in enumerate(c.faults):
            device = e.devices[int(rng.integers(len(e.devices)))] if len(e.devices) > 1 \
                else e.devices[0]
            t_ns = round(_number(e.time, rng) * 1e9)
            value = tuple(_number(v, rng) for v in e.value)
            drawn.append(("f", t_ns, device, e.mode, value))
            dispersed[f"fault_{k}_device"] = device
            dispersed[f"fault_{k}_mode"] = e.mode
            dispersed[f"fault_{k}_time_s"] = t_ns / 1e9
            dispersed[f"fault_{k}_value"] = repr([float(x) for x in value])
        rows = tuple(sorted((*rows, *drawn), key=lambda row: row[1]))  # stable
    return values, rows, dispersed


def _number(d: Drawn, rng: np.random.Generator) -> float:
    """A fault entry's number: fixed (nothing drawn), uniform or normal (one draw, as a
    dispersion's offset draws it)."""
    if d.distribution == "fixed":
        return d.a
    if d.distribution == "uniform":
        return float(_offsets(Dispersion("", "uniform", low=(d.a,), high=(d.b,)), rng, 1)[0])
    return d.a + float(_offsets(Dispersion("", "normal", sigma=(d.b,)), rng, 1)[0])


def dispersed_columns(c: Campaign) -> list[tuple[str, str, str]]:
    """The dispersed-value columns of ``c``'s rows as ``(name, arrow type, unit)``, in
    the rows' order: the keys of a draw (the same for every run: they follow the
    dispersions and the device names, not the random values), each with the parameter
    table's unit (``"1"`` for a dimensionless number, ``""`` for a seed)."""
    from ..config import SPECS, named_specs

    units = {s.name: s.unit for s in (*SPECS.values(), *named_specs(c.values))}
    own = {SCALE: "1", "commands.time.max_abs_s": "s"}
    out = []
    for key, value in _draw_once(c, run_rng(c.seed, 0))[2].items():
        base = key.split("[", 1)[0]
        if isinstance(value, str):  # a fault's device, mode, value (text)
            out.append((key, "string", ""))
            continue
        if key.startswith("fault_") and key.endswith("_time_s"):
            out.append((key, "double", "s"))
            continue
        if key in own:
            unit = own[key]
        elif key.endswith(".seed"):
            unit = ""
        elif key.endswith(".angle_rad"):
            unit = "rad"
        else:
            unit = units.get(base) or "1"
        out.append((key, "int64" if isinstance(value, int) else "double", unit))
    return out


def _scaled(rows: tuple[tuple, ...], scale: float, times: list[int] | None
            ) -> tuple[tuple, ...]:
    """Rows with forces, torques, wheel efforts and magnetorquer dipoles times ``scale``
    and each time moved by its offset [ns] (no earlier than 0), sorted stably by the new
    times; fault rows neither scaled nor moved (their offset drawn all the same)."""
    out = []
    for k, r in enumerate(rows):
        t = r[1] if times is None or r[0] == "f" else max(0, r[1] + times[k])
        if r[0] == "f":
            out.append(r)
        elif r[0] == "w":
            out.append(("w", t, r[2], r[3], tuple(x * scale for x in r[4]),
                        tuple(x * scale for x in r[5])))
        else:  # "m" wheels, "q" magnetorquers
            out.append((r[0], t, r[2], r[3], tuple(x * scale for x in r[4])))
    out.sort(key=lambda row: row[1])
    return tuple(out)


def _seconds(t_ns: int) -> str:
    """An exact decimal of ``t_ns`` [ns] in seconds (the schedule reads it back exactly)."""
    return format(Decimal(t_ns).scaleb(-9), "f")


def schedule_yaml(rows: Sequence[tuple]) -> str:
    """``rows`` as a propagate schedule (YAML): floats as repr, times exact decimals."""
    lines = ["# montecarlo: one run's commands (propagate --commands)"]
    for r in rows:
        if r[0] == "f":
            v = ", ".join(repr(float(x)) for x in r[4])
            lines.append(f"- {{t: {_seconds(r[1])}, fault: {{device: {_q(r[2])}, mode: "
                         f"{_q(r[3])}, value: [{v}]}}}}")
        elif r[0] == "w":
            f = ", ".join(repr(float(x)) for x in r[4])
            m = ", ".join(repr(float(x)) for x in r[5])
            lines.append(f"- {{t: {_seconds(r[1])}, topic: {_q(r[2])}, frame_id: {_q(r[3])}, "
                         f"force: [{f}], torque: [{m}]}}")
        else:
            key = "wheels" if r[0] == "m" else "magnetorquers"
            devs = ", ".join(f"{_q(n)}: {float(e)!r}" for n, e in zip(r[3], r[4], strict=True))
            lines.append(f"- {{t: {_seconds(r[1])}, topic: {_q(r[2])}, {key}: {{{devs}}}}}")
    return "\n".join(lines) + "\n" if rows else "[]\n"


def _q(s: str) -> str:
    import json

    return json.dumps(s)  # a JSON string is a YAML double-quoted scalar


def _floats(v: Any) -> Any:
    """Numbers of a dispersed list all floats (rcl refuses a list mixing 2 and 2.0)."""
    if isinstance(v, list) and any(isinstance(x, float) for x in v):
        return [float(x) for x in v]
    return v


def params_yaml(values: dict[str, Any]) -> str:
    """``values`` as the node's parameter file (``attitude_sim: ros__parameters``)."""
    import yaml

    params = {k: _floats(v) for k, v in values.items() if v is not None}
    return yaml.safe_dump({"attitude_sim": {"ros__parameters": params}}, sort_keys=False,
                          default_flow_style=None, width=1000)


def _check_commands(config: SimConfig, text: str) -> tuple[Sequence, Sequence]:
    """The schedule text through propagate's own reader and check (a file, as propagate
    reads one): what runs is exactly what ``--export-run`` writes."""
    from ..offline import check_schedule

    fd, path = tempfile.mkstemp(suffix=".yaml", prefix="montecarlo-")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        return check_schedule(config, path)
    finally:
        os.unlink(path)


def draw_run(c: Campaign, index: int) -> RunDraw:
    """Run ``index``'s inputs; :class:`DrawError` when ``max_redraws`` redraws all fail."""
    from ..offline import PropagateError

    rng = run_rng(c.seed, index)
    last = ""
    for attempt in range(c.max_redraws + 1):
        values, rows, dispersed = _draw_once(c, rng)
        try:
            config = build_config(values)
            text = schedule_yaml(rows)
            table, wheels = _check_commands(config, text) if rows else ((), ())
        except (ConfigError, PropagateError) as exc:
            last = str(exc)
            continue
        return RunDraw(index, values, config, text, table, wheels, dispersed, attempt)
    raise DrawError(f"run {index}: no valid draw in {c.max_redraws + 1} tries "
                    f"(max_redraws {c.max_redraws}); the last was refused: {last}")
