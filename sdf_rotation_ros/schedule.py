"""The command schedule of an offline run (wrenches, reaction-wheel motor torques,
magnetorquer dipoles, faults): what to send, when, from which file; and the commands as
:func:`.offline.run` takes them (:class:`Command`, :class:`WheelCommand`,
:class:`MagnetorquerCommand`, :class:`FaultCommand`, the wrenches held compactly in a
:class:`CommandTable`).

ROS-free. Two formats, chosen by the file's extension:

YAML (``.yaml``, ``.yml``): a list of commands ::

    - {t: 0.0, frame_id: thruster_yaw_pos, force: [1.0, 0.0, 0.0]}
    - {t: 2.5, frame_id: thruster_yaw_pos}                   # force, torque: zeros
    - {t: 3.0, frame_id: body, torque: [0, 0, 0.1], topic: wrench}
    - {t: 20.0, wheels: {rw_a: 0.05, rw_b: -0.01}}           # wheel motor torques [N m]
    - {t: 20.0, magnetorquers: {mtq_x: 0.1}}                 # magnetorquer dipoles [A m^2]
    - {t: 120.0, fault: {device: rw_b, mode: seized, value: [5.0]}}   # a fault (issue 23)

A wheel row has ``t``, ``wheels`` (a mapping wheel name → motor torque [N m], any subset
of the wheels) and optionally ``topic`` (default ``wheels/command``); it is one
``wheels/command`` message (JointState ``name[]`` / ``effort[]``) and takes none of the
wrench keys. A magnetorquer row is the same with ``magnetorquers`` (name → dipole
[A m²]; default topic ``magnetorquers/command``). A fault row has ``t`` and ``fault``, a
mapping ``{device, mode, value}`` (``value`` a list of numbers, omitted when the mode takes
none; an unquoted ``mode: off``, which YAML 1.1 reads as false, is ``off``; ``true`` is
refused with the quoting to write) and no other key; the device, mode and value are checked
against the run's configuration by :func:`.offline.check_schedule` (``faults.check``). A
row is one of the four kinds.

CSV (``.csv``): a header with ``t`` and the wrench columns ``frame_id,fx,fy,fz,tx,ty,tz``
and/or the wheel columns ``wheel,effort`` (columns in any order, an optional ``topic``
column), one command a row; blank lines and lines starting with ``#`` are skipped. A row
whose ``wheel`` cell is not empty is a wheel command (one wheel: its name in ``wheel``,
its motor torque [N m] in ``effort``; the wrench cells must then be empty); any other row
is a wrench command (its ``effort`` cell empty). Several wheels at one time are several
rows with the same ``t``. Magnetorquer rows likewise, with the columns
``magnetorquer,dipole`` (its name, its dipole [A m²]); a row fills the cells of one kind
only. ``topic`` defaults to ``wrench`` for wrench rows, ``wheels/command`` for wheel rows
and ``magnetorquers/command`` for magnetorquer rows. Fault rows likewise, with the columns
``fault_device,fault_mode,fault_value`` (the value's numbers in one cell, separated by
spaces or semicolons, or quoted with commas: ``"[0.01, 0, 0]"``; empty for none); a fault
row fills no other cell (nor ``topic``).

``t`` is in seconds from the start of the run (converted to integer ns, rounded to the
nearest ns, ties to even), ``force`` [N] and ``torque`` [N m] are x, y, z in the frame
``frame_id`` names (an application point, or the body frame / empty: at the CoM), ``topic``
defaults to ``wrench``. Times must not be negative, must not decrease and must not pass
:data:`MAX_TIME_S`. Whether a frame exists is checked by the simulator, not here. Any
problem raises :class:`ScheduleError` naming the file and line.

The file must be a regular file, read to at most :data:`.files.MAX_INPUT_BYTES` (a
directory, a device or a FIFO is refused in one line saying which). Both formats are read
incrementally (:func:`iter_schedule`): one item at a time, so the
memory a file takes to read does not grow with its length; a YAML item nested more than
:data:`MAX_DEPTH` deep or of more than :data:`MAX_ITEM_EVENTS` parts is refused before it
is built.
"""

from __future__ import annotations

import collections
import csv
import io
import math
import os
import re
import reprlib
from array import array
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from yaml import composer, constructor, events, resolver

from .core.checks import clip, shown
from .files import InputFileError, input_problem, open_input
from .yaml_safe import BoundedComposer

__all__ = ["DEFAULT_MAGNETORQUER_TOPIC", "DEFAULT_TOPIC", "DEFAULT_WHEEL_TOPIC", "MAX_TIME_S",
           "Command", "CommandTable", "FaultCommand", "MagnetorquerCommand", "ScheduleError",
           "ScheduledCommand", "ScheduledFault", "ScheduledMagnetorquerCommand",
           "ScheduledWheelCommand", "WheelCommand", "iter_schedule", "load_schedule"]

# The latest t [s]: a ROS stamp holds int32 seconds, so no run reaches further.
MAX_TIME_S = 2**31 - 1
# A command is a mapping holding lists of numbers (depth 2); deeper nesting is refused
# before it is built (PyYAML's composer recurses once per level).
MAX_DEPTH = 16
# Parser events of one item at most (a command has about 20): bounds one item's memory.
MAX_ITEM_EVENTS = 1000
# Python refuses to read integers longer than this (sys.get_int_max_str_digits()).
_INT_DIGITS = re.compile(r"Exceeds the limit \((\d+) digits\)")
_EXPONENT = re.compile(r"\s*([-+]?)([0-9_]*\.?[0-9_]*)[eE]([-+]?)([0-9]+)\s*")

DEFAULT_TOPIC = "wrench"
DEFAULT_WHEEL_TOPIC = "wheels/command"
DEFAULT_MAGNETORQUER_TOPIC = "magnetorquers/command"
CSV_COLUMNS = ("t", "frame_id", "fx", "fy", "fz", "tx", "ty", "tz")
CSV_WRENCH_COLUMNS = CSV_COLUMNS[1:]
CSV_WHEEL_COLUMNS = ("wheel", "effort")
CSV_MAGNETORQUER_COLUMNS = ("magnetorquer", "dipole")
CSV_FAULT_COLUMNS = ("fault_device", "fault_mode", "fault_value")
YAML_KEYS = ("t", "frame_id", "force", "torque", "topic", "wheels", "magnetorquers", "fault")
FAULT_KEYS = ("device", "mode", "value")
MAX_FAULT_VALUES = 16  # numbers of a fault's value at most (a mode takes 0 ... 3)
_NS = Decimal(1_000_000_000)
_ZERO3 = (0.0, 0.0, 0.0)


class ScheduleError(ValueError):
    """A schedule file that cannot be used; the message names the file, line and problem."""


class ScheduledCommand(NamedTuple):
    """One command: at ``t_ns`` [ns from the start] send ``force`` [N], ``torque`` [N m]
    (x, y, z, in frame ``frame_id``) on ``topic``."""

    t_ns: int
    topic: str
    frame_id: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]


class ScheduledWheelCommand(NamedTuple):
    """One wheel command: at ``t_ns`` [ns from the start] send the motor torques
    ``efforts`` [N m] for the wheels ``names`` on ``topic`` (a JointState)."""

    t_ns: int
    topic: str
    names: tuple[str, ...]
    efforts: tuple[float, ...]


class ScheduledMagnetorquerCommand(NamedTuple):
    """One magnetorquer command: at ``t_ns`` [ns from the start] send the dipoles
    ``dipoles`` [A m²] for the magnetorquers ``names`` on ``topic`` (a JointState)."""

    t_ns: int
    topic: str
    names: tuple[str, ...]
    dipoles: tuple[float, ...]


class ScheduledFault(NamedTuple):
    """One fault: from ``t_ns`` [ns from the start] put ``device`` in ``mode`` with
    ``value`` (checked against a configuration by :func:`.offline.check_schedule`)."""

    t_ns: int
    device: str
    mode: str
    value: tuple[float, ...]


Scheduled = (ScheduledCommand | ScheduledWheelCommand | ScheduledMagnetorquerCommand
             | ScheduledFault)
# the per-device kinds: YAML key, what a value is, CSV name and value columns, topic
_DEVICE_ROWS = {
    "wheels": ("wheel", "motor torque [N m]", "wheel", "effort", DEFAULT_WHEEL_TOPIC,
               ScheduledWheelCommand),
    "magnetorquers": ("magnetorquer", "dipole [A m^2]", "magnetorquer", "dipole",
                      DEFAULT_MAGNETORQUER_TOPIC, ScheduledMagnetorquerCommand),
}


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring, _REPR.maxother = 3, 6, 6, 60, 60


def _brief(value: Any) -> str:
    """``value`` for a message, bounded as it is built: an item made of aliases of aliases
    (each level repeating the one before) would have a repr of astronomical length."""
    return clip(_REPR.repr(value))


class _Bad(Exception):
    """A problem in one item; the loader adds file and line."""


def _seconds_to_ns(t: Decimal) -> int:
    if not t.is_finite():
        raise _Bad(f"t is not finite: {t}")
    if t < 0:
        raise _Bad(f"t is negative: {clip(str(t))} s")
    if t > MAX_TIME_S:  # also keeps t * 1e9 within Decimal's exponent range
        raise _Bad(f"t = {clip(str(t))} s is beyond the latest schedule time {MAX_TIME_S} s "
                   "(a ROS stamp holds int32 seconds)")
    return int((t * _NS).to_integral_value(rounding=ROUND_HALF_EVEN))


def _yaml_time(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Bad(f"t must be a number of seconds, got {_brief(value)}{_text_hint(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise _Bad(f"t is not finite: {value}")
    # repr() is the shortest text that reads back as the same float: 0.1 stays 0.1.
    return _seconds_to_ns(Decimal(value) if isinstance(value, int) else Decimal(repr(value)))


def _yaml_vector(value: Any, what: str) -> tuple[float, float, float]:
    if not isinstance(value, list):
        raise _Bad(f"{what} must be a list of 3 numbers [x, y, z], got {_brief(value)}")
    if len(value) != 3:
        raise _Bad(f"{what} must have 3 components [x, y, z], got {len(value)}: {_brief(value)}")
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _Bad(f"{what} must be a list of 3 numbers, got {_brief(v)} in {_brief(value)}"
                       f"{_text_hint(v)}")
    out = (float(value[0]), float(value[1]), float(value[2]))
    if not all(math.isfinite(v) for v in out):
        raise _Bad(f"{what} is not finite: {list(out)}")
    return out


def _string(value: Any, what: str, allow_empty: bool) -> str:
    if not isinstance(value, str):
        hint = " (use '' for the body frame)" if what == "frame_id" else ""
        raise _Bad(f"{what} must be a string{hint}, got {_brief(value)}")
    if not allow_empty and not value.strip():
        raise _Bad(f"{what} must not be empty")
    return value


def _text_hint(value: Any) -> str:
    """PyYAML (YAML 1.1) reads ``1e-3`` and ``1.0e308`` as text: a float needs a '.' in
    its mantissa and a sign in its exponent. Say which was missing, and the fix."""
    if not isinstance(value, str) or len(value) > 100:
        return ""
    m = _EXPONENT.fullmatch(value)
    if m is None:
        try:
            float(value)
        except ValueError:
            return ""
        return " (YAML read it as text: write the number unquoted, e.g. 0.5 or 1.0e+3)"
    sign, mantissa, exp_sign, exponent = m.groups()
    missing = []
    if "." not in mantissa:
        missing.append("a '.' in the mantissa")
        mantissa += ".0"
    if not exp_sign:
        missing.append("a sign in the exponent")
        exp_sign = "+"
    if not missing:
        return " (YAML read it as text: write the number unquoted)"
    return (f" (YAML 1.1 reads it as text: a float needs {' and '.join(missing)}; "
            f"write {sign}{mantissa}e{exp_sign}{exponent})")


class _ItemBuilder(BoundedComposer, constructor.SafeConstructor, resolver.Resolver):
    """Builds one item from its parser events, as ``yaml.safe_load`` would (tags, anchors
    across items), without holding the rest of the document."""

    def __init__(self) -> None:
        composer.Composer.__init__(self)
        constructor.SafeConstructor.__init__(self)
        resolver.Resolver.__init__(self)
        self._events: collections.deque = collections.deque()

    def check_event(self, *choices: type) -> bool:
        return bool(self._events) and (not choices or isinstance(self._events[0], choices))

    def peek_event(self) -> Any:
        return self._events[0]

    def get_event(self) -> Any:
        return self._events.popleft()

    def build(self, item_events: list) -> Any:
        self._events.extend(item_events)
        try:
            return self.construct_document(self.compose_node(None, None))
        finally:
            self._events.clear()


def _yaml_line(exc: yaml.YAMLError) -> int:
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    return mark.line + 1 if mark else 1


def _open(path: Path) -> io.BufferedReader:
    """The schedule file, a regular file read within :data:`.files.MAX_INPUT_BYTES`."""
    try:
        return open_input(path)
    except InputFileError as exc:
        raise ScheduleError(str(exc)) from None
    except OSError as exc:
        raise ScheduleError(f"{path}: cannot read: {exc.strerror}") from None


def _iter_yaml(path: Path) -> Iterator[tuple[int, Scheduled]]:
    fh = _open(path)
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)(fh)  # libyaml: C speed
    builder = _ItemBuilder()
    try:
        try:
            yield from _yaml_items(path, loader, builder)
        except yaml.reader.ReaderError as exc:
            raise ScheduleError(f"{path}: not UTF-8 text: {exc.reason} at byte "
                                f"{exc.position}") from None
        except yaml.MarkedYAMLError as exc:
            raise ScheduleError(f"{path}:{_yaml_line(exc)}: not valid YAML: "
                                f"{exc.problem or exc}") from None
        except yaml.YAMLError as exc:
            raise ScheduleError(f"{path}: not valid YAML: {clip(str(exc), 200)}") from None
        except OSError as exc:
            raise ScheduleError(f"{path}: cannot read: {exc.strerror}") from None
    finally:
        loader.dispose()
        fh.close()


def _yaml_items(path: Path, loader: Any, builder: _ItemBuilder
                ) -> Iterator[tuple[int, Scheduled]]:
    loader.get_event()  # StreamStart
    if loader.check_event(events.StreamEndEvent):
        raise ScheduleError(f"{path}:1: the file is empty (expected a list of commands)")
    loader.get_event()  # DocumentStart
    root = loader.get_event()
    if not isinstance(root, events.SequenceStartEvent):
        raise ScheduleError(f"{path}:{root.start_mark.line + 1}: expected a list of "
                            "commands ({t: …, frame_id: …, force: […], torque: […]})")
    while not loader.check_event(events.SequenceEndEvent):
        first = loader.peek_event()
        line = first.start_mark.line + 1
        item = _item_events(path, line, loader)
        try:
            try:
                data = builder.build(item)
            except yaml.YAMLError as exc:
                raise _Bad(f"cannot read the item: {clip(str(exc), 200)}") from None
            except ValueError as exc:  # int() of a number of more than 4300 digits
                digits = _INT_DIGITS.search(str(exc))
                raise _Bad("cannot read the item: "
                           + (f"a number of more than {digits.group(1)} digits" if digits
                              else clip(str(exc), 200))) from None
            yield line, _yaml_command(data)
        except _Bad as exc:
            raise ScheduleError(f"{path}:{line}: {exc}") from None
    loader.get_event()  # SequenceEnd
    loader.get_event()  # DocumentEnd
    if not loader.check_event(events.StreamEndEvent):
        extra = loader.peek_event()
        raise ScheduleError(f"{path}:{extra.start_mark.line + 1}: not valid YAML: expected a "
                            "single document (one list of commands)")


def _item_events(path: Path, line: int, loader: Any) -> list:
    """The parser events of one list item, refused when nested or sized beyond the bounds."""
    out = []
    depth = 0
    while True:
        event = loader.get_event()
        out.append(event)
        if isinstance(event, (events.SequenceStartEvent, events.MappingStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise ScheduleError(f"{path}:{line}: the item is nested more than "
                                    f"{MAX_DEPTH} deep (a command is a mapping of numbers "
                                    "and lists of 3 numbers)")
        elif isinstance(event, (events.SequenceEndEvent, events.MappingEndEvent)):
            depth -= 1
        if depth == 0:
            return out
        if len(out) > MAX_ITEM_EVENTS:
            raise ScheduleError(f"{path}:{line}: the item has more than {MAX_ITEM_EVENTS} "
                                "parts (a command has t, frame_id, force, torque, topic)")


def _yaml_device(data: dict, key: str
                 ) -> ScheduledWheelCommand | ScheduledMagnetorquerCommand:
    """A wheel (``key`` = wheels) or magnetorquer (magnetorquers) row."""
    kind, value_is, _, _, topic, cls = _DEVICE_ROWS[key]
    if extra := [k for k in data if k in ("frame_id", "force", "torque")]:
        raise _Bad(f"a {kind} command ({key}: …) takes no {', '.join(extra)} (put the wrench "
                   "in a row of its own)")
    if other := [k for k in _DEVICE_ROWS if k != key and k in data]:
        raise _Bad(f"a {kind} command ({key}: …) takes no {other[0]} (put them in a row of "
                   "their own)")
    if "t" not in data:
        raise _Bad("missing key 't'")
    devices = data[key]
    if not isinstance(devices, dict) or not devices:
        raise _Bad(f"{key} must be a mapping {{{kind} name: {value_is}}}, got "
                   f"{_brief(devices)}")
    names, values = [], []
    for name, value in devices.items():
        if not isinstance(name, str) or not name:
            raise _Bad(f"a {kind} name must be a non-empty string, got {_brief(name)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Bad(f"{key}.{clip(name)} must be a number [{value_is.split('[')[1]}, got "
                       f"{_brief(value)}{_text_hint(value)}")
        if not math.isfinite(value):
            raise _Bad(f"{key}.{clip(name)} is not finite: {value}")
        names.append(name)
        values.append(float(value))
    return cls(_yaml_time(data["t"]),
               _string(data.get("topic", topic), "topic", allow_empty=False),
               tuple(names), tuple(values))


def _fault_mode(mode: Any) -> str:
    from .faults import FaultError, mode_name

    try:
        name = mode_name(mode)
    except FaultError as exc:
        raise _Bad(f"fault.{exc}") from None
    if not name:
        raise _Bad("fault.mode must not be empty")
    return name


def _yaml_fault(data: dict) -> ScheduledFault:
    if extra := [k for k in data if k not in ("t", "fault")]:
        raise _Bad(f"a fault row (fault: …) takes no {', '.join(map(_brief, extra))} (put "
                   "commands in rows of their own)")
    if "t" not in data:
        raise _Bad("missing key 't'")
    f = data["fault"]
    if not isinstance(f, dict):
        raise _Bad(f"fault must be a mapping {{device, mode, value}}, got {_brief(f)}")
    if unknown := [k for k in f if k not in FAULT_KEYS]:
        raise _Bad(f"fault: unknown key {', '.join(map(_brief, unknown[:5]))} (known: "
                   f"{', '.join(FAULT_KEYS)})")
    for key in ("device", "mode"):
        if key not in f:
            raise _Bad(f"fault: missing key {key!r}")
    device = _string(f["device"], "fault.device", allow_empty=False)
    value = f.get("value", [])
    if not isinstance(value, list):
        raise _Bad(f"fault.value must be a list of numbers (e.g. [5.0]), got {_brief(value)}"
                   f"{_text_hint(value)}")
    if len(value) > MAX_FAULT_VALUES:
        raise _Bad(f"fault.value has {len(value)} numbers (a mode takes at most 3)")
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _Bad(f"fault.value must be a list of numbers, got {_brief(v)} in "
                       f"{_brief(value)}{_text_hint(v)}")
        if not math.isfinite(v):
            raise _Bad(f"fault.value is not finite: {_brief(value)}")
    return ScheduledFault(_yaml_time(data["t"]), device, _fault_mode(f["mode"]),
                          tuple(float(v) for v in value))


def _yaml_command(data: Any) -> Scheduled:
    if not isinstance(data, dict):
        raise _Bad("a command must be a mapping {t, frame_id, force, torque}, "
                   f"{{t, wheels}}, {{t, magnetorquers}} or {{t, fault}}, got {_brief(data)}")
    if unknown := [k for k in data if k not in YAML_KEYS]:
        raise _Bad(f"unknown key {', '.join(map(_brief, unknown[:5]))} "
                   f"(known: {', '.join(YAML_KEYS)})")
    if "fault" in data:
        return _yaml_fault(data)
    for key in _DEVICE_ROWS:
        if key in data:
            return _yaml_device(data, key)
    for key in ("t", "frame_id"):
        if key not in data:
            raise _Bad(f"missing key {key!r}")
    return ScheduledCommand(
        t_ns=_yaml_time(data["t"]),
        topic=_string(data.get("topic", DEFAULT_TOPIC), "topic", allow_empty=False),
        frame_id=_string(data["frame_id"], "frame_id", allow_empty=True),
        force=_yaml_vector(data["force"], "force") if "force" in data else _ZERO3,
        torque=_yaml_vector(data["torque"], "torque") if "torque" in data else _ZERO3,
    )


def _csv_number(cell: str, what: str) -> float:
    try:
        v = float(cell)
    except ValueError:
        raise _Bad(f"{what} is not a number: {shown(cell)}") from None
    if not math.isfinite(v):
        raise _Bad(f"{what} is not finite: {cell.strip()}")
    return v


def _csv_device_row(t: Decimal, cells: dict[str, str], key: str
                    ) -> ScheduledWheelCommand | ScheduledMagnetorquerCommand:
    """A wheel (``key`` = wheels: wheel, effort) or magnetorquer (magnetorquer, dipole) row."""
    kind, value_is, name_col, value_col, topic, cls = _DEVICE_ROWS[key]
    row = f"a {kind} row ({name_col} {shown(cells[name_col].strip())})"
    if filled := [c for c in CSV_WRENCH_COLUMNS if cells.get(c, "").strip()]:
        raise _Bad(f"{row} has wrench cells {', '.join(filled)}: put the wrench in a row of "
                   "its own")
    others = [c for k, (_, _, n, v, _, _) in _DEVICE_ROWS.items() if k != key for c in (n, v)]
    if filled := [c for c in others if cells.get(c, "").strip()]:
        raise _Bad(f"{row} has cells {', '.join(filled)} of another device: put each "
                   "device's command in a row of its own")
    if not cells.get(value_col, "").strip():
        raise _Bad(f"{value_col} is empty (the {kind}'s {value_is})")
    return cls(_seconds_to_ns(t),
               _string(cells.get("topic", "").strip() or topic, "topic", allow_empty=False),
               (cells[name_col].strip(),), (_csv_number(cells[value_col], value_col),))


_VALUE_SPLIT = re.compile(r"[\s,;]+")


def _csv_fault_row(t: Decimal, cells: dict[str, str]) -> ScheduledFault:
    """A fault row (fault_device, fault_mode, fault_value): no other cell filled."""
    device = cells["fault_device"].strip()
    row = f"a fault row (fault_device {shown(device)})"
    if filled := [c for c, v in cells.items()
                  if c not in ("t", *CSV_FAULT_COLUMNS) and v.strip()]:
        raise _Bad(f"{row} has cells {', '.join(filled)}: put each command in a row of its "
                   "own")
    mode = cells.get("fault_mode", "").strip()
    if not mode:
        raise _Bad(f"{row}: fault_mode is empty")
    text = cells.get("fault_value", "").strip()
    if text.startswith("[") and text.endswith("]"):
        text = text[1:-1]
    parts = [p for p in _VALUE_SPLIT.split(text) if p]
    if len(parts) > MAX_FAULT_VALUES:
        raise _Bad(f"fault_value has {len(parts)} numbers (a mode takes at most 3)")
    value = tuple(_csv_number(p, "fault_value") for p in parts)
    return ScheduledFault(_seconds_to_ns(t), device, mode, value)


def _iter_csv(path: Path) -> Iterator[tuple[int, Scheduled]]:
    fh = io.TextIOWrapper(_open(path), encoding="utf-8", newline="")
    reader = csv.reader(fh)
    header: list[str] | None = None
    try:
        for row in reader:
            line = reader.line_num
            if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
                continue
            if header is None:
                header = [c.strip() for c in row]
                has_wheels = any(c in header for c in CSV_WHEEL_COLUMNS)
                has_mtq = any(c in header for c in CSV_MAGNETORQUER_COLUMNS)
                has_faults = any(c in header for c in CSV_FAULT_COLUMNS)
                has_wrench = (any(c in header for c in CSV_WRENCH_COLUMNS)
                              or not (has_wheels or has_mtq or has_faults))
                need = ["t", *(CSV_WRENCH_COLUMNS if has_wrench else ()),
                        *(CSV_WHEEL_COLUMNS if has_wheels else ()),
                        *(CSV_MAGNETORQUER_COLUMNS if has_mtq else ()),
                        *(CSV_FAULT_COLUMNS[:2] if has_faults else ())]
                if missing := [c for c in need if c not in header]:
                    raise ScheduleError(
                        f"{path}:{line}: missing column {', '.join(missing)} (the header "
                        f"must have {','.join(CSV_COLUMNS)} and/or t,wheel,effort and/or "
                        "t,magnetorquer,dipole and/or t,fault_device,fault_mode[,fault_value]"
                        ", and may have topic)")
                known = (*CSV_COLUMNS, *CSV_WHEEL_COLUMNS, *CSV_MAGNETORQUER_COLUMNS,
                         *CSV_FAULT_COLUMNS, "topic")
                if unknown := [c for c in header if c not in known]:
                    raise ScheduleError(f"{path}:{line}: unknown column "
                                        f"{', '.join(map(repr, unknown))}")
                if len(set(header)) != len(header):
                    raise ScheduleError(f"{path}:{line}: a column appears twice")
                continue
            try:
                if len(row) != len(header):
                    raise _Bad(f"{len(row)} values for {len(header)} columns")
                cells = dict(zip(header, row, strict=True))
                try:
                    t = Decimal(cells["t"].strip())
                except InvalidOperation:
                    raise _Bad(f"t is not a number: {shown(cells['t'])}") from None
                if cells.get("fault_device", "").strip():
                    yield line, _csv_fault_row(t, cells)
                    continue
                if fault_cells := [c for c in CSV_FAULT_COLUMNS[1:] if cells.get(c, "").strip()]:
                    raise _Bad(f"{', '.join(fault_cells)} filled but fault_device is empty "
                               "(a fault row names its device)")
                if cells.get("wheel", "").strip():
                    yield line, _csv_device_row(t, cells, "wheels")
                    continue
                if cells.get("magnetorquer", "").strip():
                    yield line, _csv_device_row(t, cells, "magnetorquers")
                    continue
                if "frame_id" not in cells:
                    which = " / ".join(c for c in ("wheel", "magnetorquer", "fault_device")
                                       if c in cells)
                    raise _Bad(f"the {which} cell is empty (a {which} row names its "
                               f"{which if '/' not in which else 'device'})")
                if cells.get("effort", "").strip():
                    raise _Bad("a wrench row (no wheel) has an effort: name the wheel")
                if cells.get("dipole", "").strip():
                    raise _Bad("a wrench row (no magnetorquer) has a dipole: name the "
                               "magnetorquer")
                yield line, ScheduledCommand(
                    t_ns=_seconds_to_ns(t),
                    topic=_string(cells.get("topic", DEFAULT_TOPIC).strip() or DEFAULT_TOPIC,
                                  "topic", allow_empty=False),
                    frame_id=_string(cells["frame_id"].strip(), "frame_id", allow_empty=True),
                    force=tuple(_csv_number(cells[c], c) for c in ("fx", "fy", "fz")),
                    torque=tuple(_csv_number(cells[c], c) for c in ("tx", "ty", "tz")),
                )
            except _Bad as exc:
                raise ScheduleError(f"{path}:{line}: {exc}") from None
    except csv.Error as exc:
        raise ScheduleError(f"{path}:{reader.line_num}: not valid CSV: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ScheduleError(f"{path}: not UTF-8 text: {exc.reason} (after line "
                            f"{reader.line_num})") from None
    except OSError as exc:
        raise ScheduleError(f"{path}: cannot read: {exc.strerror}") from None
    finally:
        fh.close()
    if header is None:
        raise ScheduleError(f"{path}:1: the file is empty (expected the header "
                            f"{','.join(CSV_COLUMNS)})")


def iter_schedule(path: str | os.PathLike[str]) -> Iterator[tuple[int, Scheduled]]:
    """``(line, command)`` of a YAML or CSV schedule, one at a time, in file order (wrench,
    wheel, magnetorquer commands and faults interleaved); the times are checked not to decrease as
    they come."""
    p = Path(path)
    why = input_problem(p)
    if why is not None and why != "no such file":  # (a missing one: when it is opened)
        raise ScheduleError(f"{p}: {why}")
    suffix = p.suffix.lower()
    if suffix not in (".yaml", ".yml", ".csv"):
        raise ScheduleError(f"{p}: unknown schedule format {p.suffix or '(no extension)'!r} "
                            "(expected .yaml, .yml or .csv)")
    previous_ns = 0
    for line, cmd in _iter_csv(p) if suffix == ".csv" else _iter_yaml(p):
        if cmd.t_ns < previous_ns:
            raise ScheduleError(f"{p}:{line}: time goes backwards: t = {_seconds(cmd.t_ns)} s "
                                f"after {_seconds(previous_ns)} s")
        previous_ns = cmd.t_ns
        yield line, cmd


def _seconds(t_ns: int) -> str:
    """``t_ns`` in seconds for a message (exact decimal, no float overflow)."""
    return f"{Decimal(t_ns) / _NS:g}"


def load_schedule(path: str | os.PathLike[str]) -> list[Scheduled]:
    """Read a YAML or CSV schedule; commands in file order (times non-decreasing)."""
    return [cmd for _, cmd in iter_schedule(path)]


@dataclass(frozen=True)
class Command:
    """A wrench command for the simulator: acts from ``t_ns`` [ns of simulation time]."""

    t_ns: int
    topic: str
    frame_id: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]


@dataclass(frozen=True)
class WheelCommand:
    """Wheel motor torques ``efforts`` [N m] for ``names``: act from ``t_ns`` [ns]."""

    t_ns: int
    topic: str
    names: tuple[str, ...]
    efforts: tuple[float, ...]


@dataclass(frozen=True)
class MagnetorquerCommand:
    """Magnetorquer dipoles ``dipoles`` [A m²] for ``names``: act from ``t_ns`` [ns]."""

    t_ns: int
    topic: str
    names: tuple[str, ...]
    dipoles: tuple[float, ...]


@dataclass(frozen=True)
class FaultCommand:
    """A fault for the simulator: ``device`` in ``mode`` with ``value`` from ``t_ns`` [ns]
    (``Simulator.set_fault``; validated by :func:`.offline.check_schedule`)."""

    t_ns: int
    device: str
    mode: str
    value: tuple[float, ...]


class CommandTable(Sequence[Command]):
    """Commands held compactly (64 bytes each: a 200 000-entry schedule takes 13 MB, where
    :class:`Command` objects took ~90 MB); indexing builds the :class:`Command`."""

    def __init__(self) -> None:
        self._t = array("q")
        self._values = array("d")  # force x, y, z, torque x, y, z per command
        self._source = array("L")
        self._sources: list[tuple[str, str]] = []  # (topic, frame_id)
        self._index: dict[tuple[str, str], int] = {}

    def append(self, t_ns: int, topic: str, frame_id: str, force: Sequence[float],
               torque: Sequence[float]) -> None:
        key = (topic, frame_id)
        k = self._index.get(key)
        if k is None:
            k = self._index[key] = len(self._sources)
            self._sources.append(key)
        self._t.append(t_ns)
        self._values.extend((*force, *torque))
        self._source.append(k)

    def __len__(self) -> int:
        return len(self._t)

    def __getitem__(self, i):  # type: ignore[override]  # (int only, as run() indexes)
        topic, frame_id = self._sources[self._source[i]]
        v = self._values[6 * i: 6 * i + 6]
        return Command(self._t[i], topic, frame_id, (v[0], v[1], v[2]), (v[3], v[4], v[5]))

    def __iter__(self) -> Iterator[Command]:
        return (self[i] for i in range(len(self)))
