"""Propagate a validation scenario (``../shared/validation/scenarios/*.json``) to CSV.

    python -m sdf_rotation_ros.tools.scenario SCENARIO.json [--integrator rk4|euler]
                                        [--dt DT] [--out FILE.csv]

Rows ``t,qw,qx,qy,qz,wx,wy,wz`` at t = 0, sample, 2·sample, …, duration: q scalar first
(body → inertial), sign-continuous, ω in rad/s body frame: the reference CSVs' format.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import IO

from ..config import ConfigError, SimConfig, build_config, default_values
from ..core import quaternion as quat
from ..core.checks import finite_numbers
from ..core.inertia import Inertia, InertiaError
from ..core.integrators import INTEGRATORS
from ..core.quaternion import QuaternionError
from ..core.wrench import WrenchError
from ..simulator import Simulator

CSV_HEADER = "t,qw,qx,qy,qz,wx,wy,wz"


class ScenarioError(ValueError):
    """A scenario file that is missing or malformed; the message says what and where."""


@dataclass(frozen=True)
class Scenario:
    """A constant-torque case: inertia, q0 (w,x,y,z), w0 [rad/s], torque [N m], times [s]."""

    name: str
    inertia: Inertia
    q0: tuple[float, ...]
    w0: tuple[float, ...]
    torque: tuple[float, ...]
    dt: float
    duration: float
    sample: float

    @classmethod
    def load(cls, path: str) -> Scenario:
        """Read and validate a scenario JSON file."""
        try:
            with open(path, encoding="utf-8") as fh:
                data = json.load(fh)
        except OSError as exc:
            raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
        except json.JSONDecodeError as exc:
            raise ScenarioError(f"{path}: not valid JSON: {exc}") from None
        if not isinstance(data, dict):
            raise ScenarioError(f"{path}: expected a JSON object at the top level")
        try:
            return cls(
                name=str(data.get("name", path)),
                inertia=Inertia.from_matrix(_field(data, "inertia")),
                q0=_numbers(data, "q0", 4),
                w0=_numbers(data, "w0", 3),
                torque=_numbers(data, "torque", 3),
                dt=_positive(data, "dt"),
                duration=_positive(data, "duration"),
                sample=_positive(data, "sample"),
            )
        except (InertiaError, ScenarioError) as exc:
            raise ScenarioError(f"{path}: {exc}") from None

    def config(self, integrator: str = "rk4", dt: float | None = None) -> SimConfig:
        """The scenario as the node's configuration (physics at 1/dt, publications at 1/sample)."""
        dt = self.dt if dt is None else dt
        per_sample = _whole(self.sample / dt, "sample / dt")
        values = default_values()
        values.update({
            "inertia": [x for row in self.inertia.matrix for x in row],
            "initial_orientation": list(quat.to_xyzw(self.q0)),
            "initial_angular_velocity": list(self.w0),
            "integrator": integrator,
            "physics_rate": 1.0 / dt,
            "publish_rate": 1.0 / (per_sample * dt),
            "max_angular_velocity": 0.5 / dt,
            "max_torque": 1e12,
        })
        try:
            return build_config(values)
        except ConfigError as exc:
            raise ScenarioError(str(exc)) from None

    def run(self, integrator: str = "rk4", dt: float | None = None) -> Iterator[list[float]]:
        """Yield ``[t, qw, qx, qy, qz, wx, wy, wz]`` every ``sample`` s, q sign-continuous.

        Runs the node's :class:`~sdf_rotation_ros.simulator.Simulator` with the scenario's
        constant torque held from t = 0 (body frame, at the CoM).
        """
        config = self.config(integrator, dt)
        n_samples = _whole(self.duration / self.sample, "duration / sample")
        sim = Simulator(config)
        rejected = sim.command(0, "scenario", "", (0.0, 0.0, 0.0), self.torque)
        if rejected is not None:
            raise ScenarioError(rejected.message)
        prev = sim.state()[0]
        for k, s in enumerate(sim.step(n_samples * config.steps_per_publish)):
            q = s.q_NB
            if q[0] * prev[0] + q[1] * prev[1] + q[2] * prev[2] + q[3] * prev[3] < 0.0:
                q = (-q[0], -q[1], -q[2], -q[3])
            prev = q
            yield [k * self.sample, *q, *s.omega_B]


def _field(data: dict, key: str) -> object:
    if key not in data:
        raise ScenarioError(f"missing field {key!r}")
    return data[key]


def _numbers(data: dict, key: str, n: int) -> tuple[float, ...]:
    v = _field(data, key)
    if not isinstance(v, list):  # a JSON string or object is not a vector
        raise ScenarioError(f"field {key!r} must be a list of {n} numbers, got {v!r}")
    return finite_numbers(v, n, f"field {key!r}", ScenarioError)


def _positive(data: dict, key: str) -> float:
    v = _field(data, key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
        raise ScenarioError(f"field {key!r} must be a positive number, got {v!r}")
    return float(v)


def _whole(ratio: float, what: str) -> int:
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ScenarioError(f"{what} must be a whole number, got {ratio!r}")
    return n


def write_csv(rows: Iterator[Sequence[float]], out: IO[str]) -> None:
    """Write the rows with the header, each number as Python's shortest round-trip repr."""
    out.write(CSV_HEADER + "\n")
    for row in rows:
        out.write(",".join(repr(float(x)) for x in row) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(
        prog="python -m sdf_rotation_ros.tools.scenario",
        description="Propagate a validation scenario and write t,qw,qx,qy,qz,wx,wy,wz.",
    )
    parser.add_argument("scenario", help="scenario JSON file")
    parser.add_argument("--integrator", choices=sorted(INTEGRATORS), default="rk4")
    parser.add_argument("--dt", type=float, help="step [s] (default: the scenario's dt)")
    parser.add_argument("--out", help="CSV file to write (default: stdout)")
    args = parser.parse_args(argv)
    try:
        scenario = Scenario.load(args.scenario)
        if args.dt is not None and not (math.isfinite(args.dt) and args.dt > 0):
            raise ScenarioError(f"--dt must be a positive number, got {args.dt!r}")
        rows = list(scenario.run(args.integrator, args.dt))
        if args.out:
            with open(args.out, "w", encoding="utf-8", newline="") as fh:
                write_csv(iter(rows), fh)
        else:
            write_csv(iter(rows), sys.stdout)
    except (ScenarioError, QuaternionError, WrenchError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): not an error
        sys.stderr.close()
        return 0
    except OSError as exc:
        print(f"error: cannot write {args.out}: {exc.strerror}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
