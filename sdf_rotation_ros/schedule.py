"""The wrench command schedule of an offline run: what to send, when, from which file.

ROS-free. Two formats, chosen by the file's extension:

YAML (``.yaml``, ``.yml``): a list of commands ::

    - {t: 0.0, frame_id: thruster_yaw_pos, force: [1.0, 0.0, 0.0]}
    - {t: 2.5, frame_id: thruster_yaw_pos}                   # force, torque: zeros
    - {t: 3.0, frame_id: body, torque: [0, 0, 0.1], topic: wrench}

CSV (``.csv``): a header ``t,frame_id,fx,fy,fz,tx,ty,tz`` (columns in any order, an
optional ``topic`` column), one command a row; blank lines and lines starting with ``#``
are skipped.

``t`` is in seconds from the start of the run (converted to integer ns, rounded to the
nearest ns, ties to even), ``force`` [N] and ``torque`` [N m] are x, y, z in the frame
``frame_id`` names (an application point, or the body frame / empty: at the CoM), ``topic``
defaults to ``wrench``. Times must not be negative and must not decrease. Whether a frame
exists is checked by the simulator, not here. Any problem raises :class:`ScheduleError`
naming the file and line.
"""

from __future__ import annotations

import csv
import math
import os
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from pathlib import Path
from typing import Any, NamedTuple

import yaml

__all__ = ["DEFAULT_TOPIC", "ScheduleError", "ScheduledCommand", "load_schedule"]

DEFAULT_TOPIC = "wrench"
CSV_COLUMNS = ("t", "frame_id", "fx", "fy", "fz", "tx", "ty", "tz")
YAML_KEYS = ("t", "frame_id", "force", "torque", "topic")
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


class _Bad(Exception):
    """A problem in one item; the loader adds file and line."""


def _seconds_to_ns(t: Decimal) -> int:
    if not t.is_finite():
        raise _Bad(f"t is not finite: {t}")
    if t < 0:
        raise _Bad(f"t is negative: {t} s")
    return int((t * _NS).to_integral_value(rounding=ROUND_HALF_EVEN))


def _yaml_time(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Bad(f"t must be a number of seconds, got {value!r}{_text_hint(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise _Bad(f"t is not finite: {value}")
    # repr() is the shortest text that reads back as the same float: 0.1 stays 0.1.
    return _seconds_to_ns(Decimal(value) if isinstance(value, int) else Decimal(repr(value)))


def _yaml_vector(value: Any, what: str) -> tuple[float, float, float]:
    if not isinstance(value, list):
        raise _Bad(f"{what} must be a list of 3 numbers [x, y, z], got {value!r}")
    if len(value) != 3:
        raise _Bad(f"{what} must have 3 components [x, y, z], got {len(value)}: {value!r}")
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _Bad(f"{what} must be a list of 3 numbers, got {v!r} in {value!r}"
                       f"{_text_hint(v)}")
    out = (float(value[0]), float(value[1]), float(value[2]))
    if not all(math.isfinite(v) for v in out):
        raise _Bad(f"{what} is not finite: {list(out)}")
    return out


def _string(value: Any, what: str, allow_empty: bool) -> str:
    if not isinstance(value, str):
        hint = " (use '' for the body frame)" if what == "frame_id" else ""
        raise _Bad(f"{what} must be a string{hint}, got {value!r}")
    if not allow_empty and not value.strip():
        raise _Bad(f"{what} must not be empty")
    return value


def _text_hint(value: Any) -> str:
    """PyYAML (YAML 1.1) reads ``1e-3`` as text; say so when that is what happened."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        return " (YAML reads a number without a '.' before the exponent as text: write 1.0e-3)"
    return ""


def _load_yaml(path: Path, text: str) -> list[tuple[int, ScheduledCommand]]:
    loader = yaml.SafeLoader(text)
    try:
        try:
            root = loader.get_single_node()
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            line = mark.line + 1 if mark else 1
            raise ScheduleError(f"{path}:{line}: not valid YAML: {exc.problem or exc}") from None
        except yaml.YAMLError as exc:
            raise ScheduleError(f"{path}: not valid YAML: {exc}") from None
        if root is None:
            raise ScheduleError(f"{path}:1: the file is empty (expected a list of commands)")
        if not isinstance(root, yaml.SequenceNode):
            raise ScheduleError(f"{path}:{root.start_mark.line + 1}: expected a list of "
                                "commands ({t: …, frame_id: …, force: […], torque: […]})")
        out = []
        for item in root.value:
            line = item.start_mark.line + 1
            try:
                try:
                    data = loader.construct_object(item, deep=True)
                except yaml.YAMLError as exc:
                    raise _Bad(f"cannot read the item: {exc}") from None
                out.append((line, _yaml_command(data)))
            except _Bad as exc:
                raise ScheduleError(f"{path}:{line}: {exc}") from None
        return out
    finally:
        loader.dispose()


def _yaml_command(data: Any) -> ScheduledCommand:
    if not isinstance(data, dict):
        raise _Bad(f"a command must be a mapping {{t, frame_id, force, torque}}, got {data!r}")
    if unknown := [k for k in data if k not in YAML_KEYS]:
        raise _Bad(f"unknown key {', '.join(map(repr, unknown))} "
                   f"(known: {', '.join(YAML_KEYS)})")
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
        raise _Bad(f"{what} is not a number: {cell!r}") from None
    if not math.isfinite(v):
        raise _Bad(f"{what} is not finite: {cell.strip()}")
    return v


def _load_csv(path: Path, text: str) -> list[tuple[int, ScheduledCommand]]:
    reader = csv.reader(text.splitlines(keepends=True))
    header: list[str] | None = None
    out = []
    try:
        for row in reader:
            line = reader.line_num
            if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
                continue
            if header is None:
                header = [c.strip() for c in row]
                if missing := [c for c in CSV_COLUMNS if c not in header]:
                    raise ScheduleError(
                        f"{path}:{line}: missing column {', '.join(missing)} (the header "
                        f"must have {','.join(CSV_COLUMNS)} and may have topic)")
                if unknown := [c for c in header if c not in (*CSV_COLUMNS, "topic")]:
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
                    raise _Bad(f"t is not a number: {cells['t']!r}") from None
                out.append((line, ScheduledCommand(
                    t_ns=_seconds_to_ns(t),
                    topic=_string(cells.get("topic", DEFAULT_TOPIC).strip() or DEFAULT_TOPIC,
                                  "topic", allow_empty=False),
                    frame_id=_string(cells["frame_id"].strip(), "frame_id", allow_empty=True),
                    force=tuple(_csv_number(cells[c], c) for c in ("fx", "fy", "fz")),
                    torque=tuple(_csv_number(cells[c], c) for c in ("tx", "ty", "tz")),
                )))
            except _Bad as exc:
                raise ScheduleError(f"{path}:{line}: {exc}") from None
    except csv.Error as exc:
        raise ScheduleError(f"{path}:{reader.line_num}: not valid CSV: {exc}") from None
    if header is None:
        raise ScheduleError(f"{path}:1: the file is empty (expected the header "
                            f"{','.join(CSV_COLUMNS)})")
    return out


def load_schedule(path: str | os.PathLike[str]) -> list[ScheduledCommand]:
    """Read a YAML or CSV schedule; commands in file order (times non-decreasing)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".yaml", ".yml", ".csv"):
        raise ScheduleError(f"{p}: unknown schedule format {p.suffix or '(no extension)'!r} "
                            "(expected .yaml, .yml or .csv)")
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScheduleError(f"{p}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ScheduleError(f"{p}: not UTF-8 text: {exc.reason} at byte {exc.start}") from None
    items = _load_csv(p, text) if suffix == ".csv" else _load_yaml(p, text)
    previous_ns = 0
    for line, cmd in items:
        if cmd.t_ns < previous_ns:
            raise ScheduleError(f"{p}:{line}: time goes backwards: t = {cmd.t_ns / 1e9:g} s "
                                f"after {previous_ns / 1e9:g} s")
        previous_ns = cmd.t_ns
    return [cmd for _, cmd in items]
