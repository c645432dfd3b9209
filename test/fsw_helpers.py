"""The example flight software without ROS (``examples/fsw_ccsds_*.py``) against the node
over the CCSDS/UDP bus in lockstep: load an example as a module, run it with no ROS
importable check, and start a paused master node with the bus on, its telemetry to the
example's link and its telecommand port read from its log, stepped by a harness.

conftest.py has already put DDS on loopback and chosen this run's ROS_DOMAIN_ID.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
from typing import Any

from examples_loader import load_example, run_without_ros  # noqa: F401  (re-exported)

from sdf_rotation_ros.ros.harness import Harness

from ros_helpers import start_sim, write_params

REPO = Path(__file__).resolve().parents[1]
# a paused master with the bus on, its telecommand port chosen by the node
MASTER = {"clock_mode": "master", "start_paused": True,
          "ccsds_udp": {"enabled": True, "listen_port": 0}}


@contextmanager
def fsw_node(example: ModuleType, tmp: Path, params_files: Sequence[Path], ns: str,
             params: dict) -> Iterator[tuple[Any, Harness]]:
    """The node of ``params_files`` then ``params`` (on top: :data:`MASTER` and more) in
    namespace ``ns``, its telemetry to a new ``example.CcsdsLink``: yields the link, its
    telecommand address set, and the harness. At the end both are closed and the node
    must stop cleanly, without a traceback."""
    link = example.CcsdsLink(("127.0.0.1", 0), ("127.0.0.1", 0))
    fast = write_params(tmp / "fast.yaml", {  # after the params files: these win
        **params, "ccsds_udp": {**params["ccsds_udp"], "telemetry_port": link.port}})
    files = [a for f in params_files for a in ("--params-file", str(f))]
    proc = start_sim(tmp, None, extra=[*files, "--params-file", str(fast), "-r", f"__ns:={ns}"])
    try:
        harness = Harness(f"{ns}/attitude_sim", states=False)
        m = re.search(r"telecommands on 127\.0\.0\.1:(\d+)", proc.output())
        assert m, proc.output()
        link.command_address = ("127.0.0.1", int(m.group(1)))
    except BaseException:
        proc.stop()
        link.close()
        raise
    try:
        yield link, harness
    finally:
        harness.close()
        link.close()
        assert proc.stop() == 0, proc.output()
        assert "Traceback" not in proc.output()
