"""The ROS-free Simulator as the core tests build it (defaults, overrides, a grid start),
and what the offline (``propagate``) tests read back from a run."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import yaml

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.simulator import Simulator


def make_simulator(epoch_ns: int, **overrides: Any) -> Simulator:
    """A Simulator on the built-in defaults with ``overrides``, its grid starting at
    ``epoch_ns``."""
    values = default_values()
    values.update(overrides)
    sim = Simulator(build_config(values))
    sim.start(epoch_ns)
    return sim


ISSUE_22_KEYS = ("epoch", "sun", "magnetic_field", "magnetorquer_names", "magnetorquers",
                 "magnetometer_names", "magnetometers", "sun_sensor_names", "sun_sensors")


def issue12_microsat() -> Path:
    """config/microsat.yaml as issue 12 made it (wheels, IMU, star tracker, gravity
    gradient): the file without issue 22's magnetics devices and environment keys, as a
    params file in a new temporary directory (the issue-12 tests assert on exactly those
    devices)."""
    repo = Path(__file__).resolve().parents[1]
    data = yaml.safe_load((repo / "config" / "microsat.yaml").read_text())
    params = data["/**"]["ros__parameters"]
    for key in ISSUE_22_KEYS:
        params.pop(key, None)
    path = Path(tempfile.mkdtemp(prefix="microsat12-")) / "microsat.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def read_csv(path: Path) -> tuple[list[str], list[list[float]]]:
    """A ``propagate --csv`` file: its column names and its rows as floats."""
    lines = path.read_text().splitlines()
    return lines[0].split(","), [[float(x) for x in ln.split(",")] for ln in lines[1:]]


def same_quat(a, b) -> bool:
    """Whether two quaternions are the same attitude bit for bit (q or −q)."""
    return tuple(a) == tuple(b) or tuple(a) == tuple(-x for x in b)


def assert_refused_before_running(capsys, sched: Path, line: int, words: list[str],
                                  out: Path) -> None:
    """``propagate`` refused schedule ``sched`` with one stderr line naming the file and
    ``line`` and holding each of ``words``, and wrote no ``out`` (nor a part of it)."""
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert f"{sched}:{line}:" in err[0], err[0]
    for w in words:
        assert w in err[0], err[0]
    assert not out.exists() and not list(out.parent.glob(out.name + "*"))


def step_each(sim: Simulator, n: int) -> tuple[list, list]:
    """``n`` steps of ``sim`` one at a time (a node's stepping must not matter): the
    samples and the readings taken after each step."""
    samples, readings = [], []
    for _ in range(n):
        samples += sim.step(1)
        readings += sim.take_readings()
    return samples, readings
