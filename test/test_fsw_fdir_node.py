"""The FDIR example against a node (``examples/fsw_ccsds_fdir.py --lockstep``): a paused
master ``attitude_sim`` with the CCSDS bus, stepped a second at a time by the test
harness, the faults sent by the test conductor as SET_FAULT telecommands (0x1891) on the
bus. Its telemetry datagrams are byte for byte those of the in-process run
(test_fsw_fdir.py asserts that run's figures), and so are its detections and commands.
"""

from __future__ import annotations

from pathlib import Path

from fsw_helpers import MASTER, fsw_node, load_example
from ros_helpers import init_rclpy, write_params

REPO = Path(__file__).resolve().parents[1]
F = load_example(REPO / "examples" / "fsw_ccsds_fdir.py")
NS = "/fsw_fdir_t"
DURATION_S = 450.0  # the whole scenario


def test_the_node_run_gives_the_in_process_datagrams_and_detections(tmp_path):
    init_rclpy()
    biased = write_params(tmp_path / "bias.yaml", {"wheels": {
        name: {"initial_speed": speed} for name, speed in zip(F.WHEEL_NAMES, F.BIAS_SPEEDS,
                                                              strict=True)}})
    files = [REPO / f for f in F.PARAMS_FILES] + [biased]
    with fsw_node(F, tmp_path, files, NS, MASTER) as (link, harness):
        node, tap_node = F.run_on(link, harness, DURATION_S, record=True)
    here, tap_here = F.run(DURATION_S, record=True)
    assert len(tap_node.datagrams) > 10 * DURATION_S
    assert tap_node.datagrams == tap_here.datagrams
    assert node.detections == here.detections
    assert F.SEIZE_T < node.detections["wheel"] <= F.SEIZE_T + 5.0
    assert F.STUCK_T < node.detections["gyro"] <= F.STUCK_T + 15.0
    assert [u.tobytes() for _, u in node.sent] == [u.tobytes() for _, u in here.sent]
    # both SET_FAULTs taken: no command error, nothing refused (housekeeping 0x0890)
    _, errors, _, _, *bad = node.housekeeping
    assert errors == 0 and bad == [0] * 5
