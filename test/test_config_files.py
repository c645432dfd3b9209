"""Every parameter file in config/ (issue 22: microsat.yaml's magnetics devices, the new
cubesat_3u.yaml): accepted as the node reads it, runs in the Simulator with each of its
devices' readings, and the node starts on it (one ready line, no traceback, exit 0 on
SIGINT)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.simulator import Simulator

REPO = Path(__file__).resolve().parents[1]
CONFIGS = sorted((REPO / "config").glob("*.yaml"))


def test_the_config_directory_has_the_issue_22_spacecraft():
    assert {p.name for p in CONFIGS} >= {"attitude_sim.yaml", "microsat.yaml",
                                         "cubesat_3u.yaml"}


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_each_config_runs_in_the_simulator_with_every_device_reading(path):
    cfg = build_config(load_params_file(str(path)))
    sim = Simulator(cfg)
    sim.start(0)
    samples = sim.step(round(cfg.physics_rate))  # 1 s
    readings = sim.take_readings()
    names = {r.name for r in readings}
    sensors = [*cfg.imus, *cfg.magnetometers, *cfg.sun_sensors]
    assert {s.name for s in sensors} <= names
    assert sim.fault is None and all(math.isfinite(c) for s in samples for c in s.omega_B)
    if cfg.magnetorquers:
        assert samples[-1].magnetorquers.dipole_Am2 == (0.0,) * len(cfg.magnetorquers)


def test_cubesat_3u_is_the_box_it_says():
    cfg = build_config(load_params_file(str(REPO / "config" / "cubesat_3u.yaml")))
    m, a, b, c = 4.0, 0.1, 0.1, 0.34
    np.testing.assert_allclose(np.diag(cfg.inertia.matrix),
                               [m * (b * b + c * c) / 12, m * (a * a + c * c) / 12,
                                m * (a * a + b * b) / 12], rtol=2e-3)
    assert not cfg.wheels and not cfg.star_trackers and cfg.mass == 4.0
    assert [t.max_dipole for t in cfg.magnetorquers] == [0.2] * 3
    assert len(cfg.sun_sensors) == 6 and {s.type for s in cfg.sun_sensors} == {"coarse"}
    assert cfg.disturbance_torques == ("gravity_gradient",)
    assert cfg.orbit.radius == 6_878_137.0
    assert math.degrees(cfg.orbit.inclination) == pytest.approx(97.4, abs=1e-6)
    # ~10 deg/s tip-off; eclipses (beta ~ 0 at the equinox, RAAN 0)
    assert math.degrees(math.hypot(*cfg.omega0_B)) == pytest.approx(10.0, abs=0.2)
    sim = Simulator(cfg)
    lit = sim.environment.illumination(np.linspace(0.0, cfg.orbit.period, 600))
    assert lit.min() == 0.0 and 0.3 < np.mean(lit < 0.5) < 0.45


@pytest.mark.parametrize("path", [REPO / "config" / "microsat.yaml",
                                  REPO / "config" / "cubesat_3u.yaml"],
                         ids=["microsat", "cubesat_3u"])
def test_each_sun_sensor_looks_out_of_its_own_face(path):
    from sdf_rotation_ros.core import quaternion as quat

    cfg = build_config(load_params_file(str(path)))
    normals = {s.name: np.round(quat.rotate_body_to_inertial(s.q_BS, (0.0, 0.0, 1.0)), 12)
               for s in cfg.sun_sensors}
    want = {"css_px": (1, 0, 0), "css_mx": (-1, 0, 0), "css_py": (0, 1, 0),
            "css_my": (0, -1, 0), "css_pz": (0, 0, 1), "css_mz": (0, 0, -1)}
    assert {k: tuple(v) for k, v in normals.items()} == want


def test_the_node_starts_on_every_config(tmp_path):
    from startup_helpers import Case, run_all

    cases = [Case(p.stem, ["--ros-args", "--params-file", str(p), "-r", f"__ns:=/{p.stem}"],
                  stop_after="attitude_sim ready") for p in CONFIGS]
    results = run_all(cases, tmp_path)
    for p in CONFIGS:
        r = results[p.stem]
        assert r.code == 0 and "Traceback" not in r.stderr, f"{p.name}: exit {r.code}\n" \
            f"{r.stderr[-2000:]}"
        assert "attitude_sim ready" in r.stderr
