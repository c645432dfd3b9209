"""Lockstep without ROS: the :class:`~sdf_rotation_ros.simulator.Simulator` and the buses its
configuration enables, in the caller's process, stepped on demand.

For flight software that speaks only a bus (``examples/fsw_ccsds_*.py --in-process``) and
its own CI: the same packets and frames as the node's, in the same order, with the same
rule for commands (what a port received before :meth:`BusLockstep.step` acts from the
first step of it), but no DDS, no node process and no service round trip per step. It is
the driver the node's master clock mode is in lockstep (``run_steps``: poll, step, emit),
without the ROS publications; the node itself is what to test the ROS side against.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..config import SimConfig, build_config, load_params_files
from ..output_guard import finite_outputs
from ..simulator import Sample, Simulator
from .ports import open_buses
from .private import default_run_dir


class BusLockstep:
    """The Simulator of ``config`` with its buses open, at the grid's first time, its
    first publication (the state at that time) already sent, as a paused master node
    has. Use it as a context manager, or call :meth:`close`. ``run_dir``: where the
    UARTs' default links go (None: the default run directory, made private)."""

    def __init__(self, config: SimConfig, run_dir: str | None = None) -> None:
        self.config = config
        self.warnings: list[tuple[str, str]] = []  # (key, text), as the node would log them
        self.dropped_non_finite = 0  # samples and readings the last-line guard held back
        self.sim = Simulator(config)
        self.sim.start(config.start_time_ns)
        self.buses = open_buses(config, self.sim, self._warn,
                                run_dir if run_dir is not None
                                else default_run_dir("attitude_sim_lockstep"))
        self._emit(self.sim.step(0))

    @classmethod
    def from_files(cls, params_files: Sequence[str],
                   overrides: Mapping[str, Any] | None = None) -> BusLockstep:
        """The configuration of ``params_files`` (later ones win, as several
        ``--params-file``) then ``overrides`` (flat, dotted names)."""
        values = load_params_files(params_files)
        values.update(overrides or {})
        return cls(build_config(values))

    @property
    def step_ns(self) -> int:
        """The physics step [ns]."""
        return self.sim.step_ns

    @property
    def time_ns(self) -> int:
        """The simulation time reached [ns]."""
        return self.sim.time_ns

    def step(self, n: int) -> list[Sample]:
        """Take what the buses received, then ``n`` physics steps; everything due in them
        is on the buses when this returns. The publications of the steps, oldest first."""
        self.buses.poll(self.sim.time_ns)
        return self._emit(self.sim.step(n))

    def _emit(self, samples: list[Sample]) -> list[Sample]:
        samples, readings, bad_s, bad_r = finite_outputs(samples, self.sim.take_readings())
        self.dropped_non_finite += bad_s + bad_r
        self.buses.emit(samples, readings)
        return samples

    def _warn(self, key: str, text: str) -> None:
        self.warnings.append((key, text))

    def port(self, name: str) -> Any:
        """The open port of bus ``name`` (``ccsds_udp``, or a UART's device name);
        ``KeyError`` if the configuration does not enable it."""
        for p in self.buses.ports:
            if p.name == name:
                return p
        raise KeyError(f"no bus port {name!r} is open")

    def snapshot(self) -> dict[str, Any]:
        """The buses' counters (as in the node's ``/diagnostics``)."""
        return self.buses.snapshot()

    def close(self) -> None:
        self.buses.close()

    def __enter__(self) -> BusLockstep:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
