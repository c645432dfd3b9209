"""The node's fault parameters without ROS (issue 23): the devices whose ``faults.*`` the
node declares are the fault table's, in its order; a start-up file's faults are read and
checked as the node reads them (config/microsat.yaml with examples/microsat_unloading.yaml:
every kind of device)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sdf_rotation_ros import faults
from sdf_rotation_ros.config import (
    ConfigError,
    build_config,
    fault_device_names,
    fault_param_specs,
    load_params_files,
)
from sdf_rotation_ros.fault_params import fault_numbers, initial_faults
from sdf_rotation_ros.faults import Fault, FaultError

REPO = Path(__file__).resolve().parents[1]
FILES = [str(REPO / "config" / "microsat.yaml"), str(REPO / "examples" / "microsat_unloading.yaml")]


def values(**overrides):
    return {**load_params_files(FILES), **overrides}


@pytest.mark.parametrize("extra", [
    {},
    {"ccsds_udp.enabled": True},
    {"uart_devices": ["imu", "star_tracker", "wheels"], "ccsds_udp.enabled": True},
])
def test_the_declared_devices_are_the_fault_tables_in_its_order(extra):
    v = values(**extra)
    names = fault_device_names(v)
    assert names == faults.device_order(build_config(v))
    assert len(names) > 20  # IMU channels, sensors, wheels, torquers, points (and links)
    specs = fault_param_specs(v)
    assert [s.name for s in specs] == [f"faults.{d}.{w}" for d in names
                                       for w in ("mode", "value")]
    assert all(not s.read_only for s in specs)
    assert {s.default for s in specs if s.name.endswith(".mode")} == {"none"}


def test_start_up_faults_are_read_and_checked():
    v = values(**{"faults.rw_b.mode": "seized", "faults.rw_b.value": [5],
                  "faults.magnetometer.mode": False,  # YAML 1.1's unquoted off
                  "faults.imu.gyro.mode": "none", "faults.imu.gyro.value": [0.3]})
    got = initial_faults(build_config(v), v)
    # in the table's order; the value with mode none is kept, not a fault
    assert got == (Fault("magnetometer", "off"), Fault("rw_b", "seized", (5.0,)))
    assert initial_faults(build_config(values()), values()) == ()


@pytest.mark.parametrize("overrides,words", [
    ({"faults.rw_b.mode": True}, "write the mode in quotes"),
    ({"faults.rw_b.mode": "seized"}, "rw_b seized: value needs 1 number, got 0"),
    ({"faults.rw_b.mode": "bogus"}, "rw_b: unknown mode 'bogus'"),
    ({"faults.magnetometer.mode": "intermittent", "faults.magnetometer.value": [1.5]},
     "outside [0, 1]"),
    ({"faults.rw_b.value": [math.nan]}, "not finite"),  # even while the mode is none
    ({"faults.rw_b.value": ["a"]}, "is not a list of numbers"),
])
def test_bad_start_up_faults_are_one_line_naming_the_parameter(overrides, words):
    v = values(**overrides)
    with pytest.raises(ConfigError) as err:
        initial_faults(build_config(v), v)
    text = str(err.value)
    device = next(iter(overrides)).split(".")[1]
    assert words in text and f"'faults.{device}.mode' / 'faults.{device}.value'" in text
    assert "\n" not in text


def test_fault_numbers():
    assert fault_numbers("d", [1, 2.5]) == (1.0, 2.5)
    assert fault_numbers("d", ()) == ()
    for bad in ("abc", 3.0, [True], [None], [math.inf]):
        with pytest.raises(FaultError):
            fault_numbers("d", bad)
