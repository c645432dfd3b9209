"""The plot tool: roll/pitch/yaw view, invariants, loaders, PNG output, bad input."""

from __future__ import annotations

import math
import struct
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.inertia import Inertia
from sdf_rotation_ros.core.propagator import Propagator
from sdf_rotation_ros.tools import plot, scenario

from reference import write_scenario

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PARAMS = Path(__file__).resolve().parents[1] / "config" / "attitude_sim.yaml"


def zyx_quaternion(roll: float, pitch: float, yaw: float) -> quat.Quat:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` as a scalar-first quaternion (body → inertial)."""
    q = quat.multiply(quat.from_axis_angle((0, 0, 1), yaw), quat.from_axis_angle((0, 1, 0), pitch))
    return quat.multiply(q, quat.from_axis_angle((1, 0, 0), roll))


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from the IHDR chunk, after checking the PNG signature."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


# ----------------------------------------------------------------- roll, pitch, yaw


@pytest.mark.parametrize(
    "axis, angle, expect_deg",
    [
        ((0, 0, 1), math.pi / 2, (0.0, 0.0, 90.0)),  # 90° yaw: body x points along inertial y
        ((0, 0, 1), -math.pi / 2, (0.0, 0.0, -90.0)),
        ((0, 1, 0), math.radians(30), (0.0, 30.0, 0.0)),
        ((1, 0, 0), math.radians(-45), (-45.0, 0.0, 0.0)),
        ((1, 0, 0), math.pi, (180.0, 0.0, 0.0)),
        ((0, 0, 1), 0.0, (0.0, 0.0, 0.0)),
    ],
)
def test_single_axis_rotations_give_their_angle(axis, angle, expect_deg):
    got = np.degrees(plot.euler_zyx(quat.from_axis_angle(axis, angle)))
    # ±180° roll is the same angle; compare on the circle
    diff = (got - np.array(expect_deg) + 180.0) % 360.0 - 180.0
    assert np.allclose(diff, 0.0, atol=1e-12), got


def test_90_deg_yaw_maps_body_x_to_inertial_y():
    q = quat.from_axis_angle((0, 0, 1), math.pi / 2)
    assert np.allclose(quat.rotate_body_to_inertial(q, (1, 0, 0)), (0, 1, 0), atol=1e-15)
    assert plot.euler_zyx(q)[2] == pytest.approx(math.pi / 2, abs=1e-15)


def test_zyx_angles_are_recovered_and_the_order_matters():
    rng = np.random.default_rng(3)
    for _ in range(200):
        roll, yaw = rng.uniform(-math.pi, math.pi, 2)
        pitch = rng.uniform(-1.5, 1.5)
        got = plot.euler_zyx(zyx_quaternion(roll, pitch, yaw))
        assert np.allclose(got, (roll, pitch, yaw), atol=1e-12)
    # the same three angles composed X-Y-Z instead of Z-Y-X are a different attitude
    q_xyz = quat.multiply(quat.multiply(quat.from_axis_angle((1, 0, 0), 0.3),
                                        quat.from_axis_angle((0, 1, 0), 0.4)),
                          quat.from_axis_angle((0, 0, 1), 0.5))
    assert not np.allclose(plot.euler_zyx(q_xyz), (0.3, 0.4, 0.5), atol=1e-3)


def test_vectorised_and_sign_invariant():
    qs = np.array([zyx_quaternion(0.1 * k, 0.05 * k, -0.2 * k) for k in range(10)])
    many = plot.euler_zyx(qs)
    assert many.shape == (10, 3)
    assert np.allclose(many, [plot.euler_zyx(q) for q in qs], atol=0)
    assert np.allclose(plot.euler_zyx(-qs), many, atol=1e-15)  # q and −q: one attitude


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("delta", [0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3])
def test_gimbal_lock_neighbourhood_is_finite_and_reproduces_the_attitude(sign, delta):
    roll, yaw = 0.7, -2.1
    pitch = sign * (math.pi / 2 - delta)
    q = zyx_quaternion(roll, pitch, yaw)
    got = plot.euler_zyx(q)
    assert np.all(np.isfinite(got))
    assert abs(got[1]) <= math.pi / 2 and got[1] * sign > 0
    # roll and yaw are not separable at the lock, but the angles must give back q
    back = zyx_quaternion(*got)
    assert quat.angle_between(q, back) < 1e-7
    if delta >= 1e-6:  # far enough from the lock, each angle on its own is defined
        assert np.allclose(got, (roll, pitch, yaw), atol=1e-8)


# --------------------------------------------------------------- loaders, invariants


def scenario_json(tmp_path: Path, name: str) -> Path:
    """The validation case ``name`` as a scenario file, written by the test (no ../shared)."""
    return write_scenario(tmp_path, name)


def scenario_csv(tmp_path: Path, name: str, integrator: str = "rk4") -> Path:
    out = tmp_path / f"{name}_{integrator}.csv"
    rc = scenario.main([str(scenario_json(tmp_path, name)), "--integrator", integrator,
                        "--out", str(out)])
    assert rc == 0
    return out


def test_rk4_torque_free_run_has_no_visible_drift(tmp_path):
    sc = scenario.Scenario.load(str(scenario_json(tmp_path, "c_dzhanibekov")))
    assert sc.torque == (0.0, 0.0, 0.0)
    run = plot.load_csv(str(scenario_csv(tmp_path, "c_dzhanibekov")),
                        np.array(sc.inertia.matrix))
    assert run.t_s[-1] == pytest.approx(sc.duration)
    inv = plot.invariants(run)
    assert inv.energy[0] == inv.h_norm[0] == inv.h_inertial[0] == 0.0
    # README: RK4 keeps E and |H| to 6e-11 here; the direction of H_N is only as good as
    # the attitude (3.2e-8 rad after 100 s on this intermediate-axis case)
    assert np.max(np.abs(inv.energy)) < 1e-9
    assert np.max(np.abs(inv.h_norm)) < 1e-9
    assert np.max(inv.h_inertial) < 1e-8
    # the same figures as the core's own invariants at the end of the run
    prop = Propagator(sc.inertia, sc.q0, sc.w0, dt=sc.dt)
    e0, h0 = prop.kinetic_energy(), np.array(prop.angular_momentum_N())
    prop.step(round(sc.duration / sc.dt))
    assert inv.energy[-1] == pytest.approx(prop.kinetic_energy() / e0 - 1.0, abs=1e-14)
    h1 = np.array(prop.angular_momentum_N())
    assert inv.h_inertial[-1] == pytest.approx(
        np.linalg.norm(h1 - h0) / np.linalg.norm(h0), abs=1e-14)


def test_euler_drift_is_visible_and_positive(tmp_path):
    sc = scenario.Scenario.load(str(scenario_json(tmp_path, "c_dzhanibekov")))
    run = plot.load_csv(str(scenario_csv(tmp_path, "c_dzhanibekov", "euler")),
                        np.array(sc.inertia.matrix))
    inv = plot.invariants(run)
    assert inv.energy[-1] > 0.05  # explicit Euler adds energy (25 % in 100 s here)
    assert inv.h_norm[-1] > 0.05


def test_invariants_follow_the_torque_impulse(tmp_path):
    # b_torque_spinup: a held torque about a principal axis from rest, so H_N = τ_N t
    sc = scenario.Scenario.load(str(scenario_json(tmp_path, "b_torque_spinup")))
    csv = scenario_csv(tmp_path, "b_torque_spinup")
    run = plot.load_csv(str(csv), np.array(sc.inertia.matrix),
                        (np.array([0.0]), np.array([sc.torque])))
    h_N = plot._rotate_body_to_inertial(run.q_NB, run.omega_B @ run.inertia_B.T)
    tau_N = np.array(quat.rotate_body_to_inertial(sc.q0, sc.torque))
    h0 = np.array(quat.rotate_body_to_inertial(sc.q0, sc.inertia.times(sc.w0)))
    assert np.allclose(h_N, h0 + np.outer(run.t_s, tau_N), rtol=0, atol=1e-9)


def test_invariants_of_a_run_from_rest_are_scaled_by_their_largest_value():
    inertia = Inertia.from_values([8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4])
    prop = Propagator(inertia, dt=0.01)
    rows = []
    for k in range(400):
        prop.set_torque((0.0, 0.5, 0.1) if k < 200 else (0.0, 0.0, 0.0))  # then coast
        rows.append((prop.t, *prop.q_NB, *prop.omega_B))
        prop.step()
    data = np.array(rows)
    run = plot.RunData(data[:, 0], data[:, 1:5], data[:, 5:8], inertia_B=np.array(inertia.matrix))
    inv = plot.invariants(run)
    assert inv.scale == "max"
    for key in ("energy", "h_norm", "h_inertial"):
        change = getattr(inv, key)
        assert np.all(np.isfinite(change)) and change[0] == 0.0
        assert np.max(change) == pytest.approx(1.0, abs=1e-12)
        coast = change[201:]  # torque free from step 200 on: constant to RK4 accuracy
        assert np.ptp(coast) < 1e-10, key
    at_rest = plot.RunData(data[:1, 0], data[:1, 1:5], data[:1, 5:8], inertia_B=np.eye(3))
    assert plot.invariants(at_rest).scale == "none"


def test_csv_loader_reads_the_runner_rows_exactly(tmp_path):
    csv = scenario_csv(tmp_path, "a_pure_spin")
    sc = scenario.Scenario.load(str(scenario_json(tmp_path, "a_pure_spin")))
    rows = np.array(list(sc.run()))
    run = plot.load_csv(str(csv))
    assert np.array_equal(run.t_s, rows[:, 0])
    assert np.array_equal(run.q_NB, rows[:, 1:5])
    assert np.array_equal(run.omega_B, rows[:, 5:8])
    assert run.torque_B is None and run.inertia_B is None


def stamped(ns: int, **fields):
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(
        sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)), **fields)


def fake_bag(records):
    def read_messages(path, topics=None):
        for topic, ns, msg in records:
            if topics is None or topic in topics:
                yield SimpleNamespace(topic=topic, msgtype="", log_time_ns=ns + 5, msg=msg)
    return read_messages


def test_bag_loader_pairs_pose_and_twist_by_stamp_and_reorders_the_quaternion():
    t0 = 1_700_000_000_000_000_000
    records = []
    for k in range(5):
        ns = t0 + k * 10_000_000
        q = quat.from_axis_angle((0, 0, 1), 0.1 * k)
        xyzw = quat.to_xyzw(q)
        records.append(("/pose", ns, stamped(ns, pose=SimpleNamespace(orientation=SimpleNamespace(
            x=xyzw[0], y=xyzw[1], z=xyzw[2], w=xyzw[3])))))
        if k != 3:  # a twist lost: that state is left out, not mis-paired
            records.append(("/twist", ns, stamped(ns, twist=SimpleNamespace(
                angular=SimpleNamespace(x=0.0, y=0.0, z=10.0 + k)))))
    records.append(("/net_wrench", t0 + 15_000_000, stamped(
        t0 + 15_000_000, wrench=SimpleNamespace(torque=SimpleNamespace(x=0.0, y=0.5, z=0.0)))))
    records.append(("/other", t0, None))
    run = plot.load_bag("bag", np.eye(3), reader=fake_bag(records))
    assert np.allclose(run.t_s, [0.0, 0.01, 0.02, 0.04], atol=1e-12)
    assert np.allclose(run.omega_B[:, 2], [10, 11, 12, 14])
    assert np.allclose(run.q_NB[1], quat.from_axis_angle((0, 0, 1), 0.1))  # w first again
    assert np.allclose(run.torque_t_s, [0.015]) and np.allclose(run.torque_B, [[0, 0.5, 0]])


def test_bag_without_pose_twist_pairs_is_one_clear_error():
    with pytest.raises(plot.PlotError, match="no /pose and /twist messages"):
        plot.load_bag("bag", reader=fake_bag([]))


# ------------------------------------------------------------------- figures, CLI


def test_figures_are_written_as_pngs(tmp_path, capsys):
    csv = scenario_csv(tmp_path, "e_full_inertia_torque")
    out = tmp_path / "figs"
    rc = plot.main([str(csv), "--output", str(out), "--prefix", "e",
                    "--scenario", str(scenario_json(tmp_path, "e_full_inertia_torque"))])
    assert rc == 0
    kinds = ("attitude", "rates", "torque", "invariants")
    paths = [out / f"e_{k}.png" for k in kinds]
    assert capsys.readouterr().out.split() == [str(p) for p in paths]
    for p in paths:
        width, height = png_size(p)
        assert width >= 500 and height >= 300
        assert p.stat().st_size > 10_000  # axes, lines and text, not an empty canvas


def test_without_inertia_or_torque_only_attitude_and_rates(tmp_path, capsys):
    csv = scenario_csv(tmp_path, "s_sanity_spin_z")
    assert plot.main([str(csv), "--output", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    assert sorted(p.name for p in tmp_path.glob("*.png")) == [
        "s_sanity_spin_z_rk4_attitude.png", "s_sanity_spin_z_rk4_rates.png"]
    assert "no energy / |H| figure" in captured.err


def test_params_file_gives_the_inertia(tmp_path):
    csv = scenario_csv(tmp_path, "s_sanity_spin_z")
    assert plot.main([str(csv), "--output", str(tmp_path), "--params-file", str(PARAMS)]) == 0
    assert png_size(tmp_path / "s_sanity_spin_z_rk4_invariants.png")[0] > 0


@pytest.mark.parametrize(
    "content, words",
    [
        ("t,qw,qx,qy,qz,wx,wy,wz\n0,1,0,0,0,0,0,0\n0.1,1,0,0,0,0,zero,0\n", "line 3: not a row"),
        ("t,qw,qx,qy,qz,wx,wy,wz\n0,1,0,0,0,0,0\n", "line 2: expected 8 values, got 7"),
        ("t,qw,qx,qy,qz,wx,wy,wz\n0,1,0,0,0,nan,0,0\n", "line 2: not finite"),
        ("t,qw,qx,qy,qz,wx,wy,wz\n1,1,0,0,0,0,0,0\n0,1,0,0,0,0,0,0\n", "time goes backwards"),
        ("t,qw,qx,qy,qz,wx,wy,wz\n0,0,0,0,0,0,0,0\n", "quaternion is zero"),
        ("t,qx,qy,qz,qw,wx,wy,wz\n0,0,0,0,1,0,0,0\n", "line 1: expected the header"),
        ("t,qw,qx,qy,qz,wx,wy,wz\n", "no data rows"),
        ("", "expected the header"),
    ],
)
def test_bad_csv_is_one_line_and_exit_2(tmp_path, capsys, content, words):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    assert plot.main([str(bad), "--output", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and words in err, err
    assert not list(tmp_path.glob("*.png"))


def test_bad_inertia_source_is_one_line_and_exit_2(tmp_path, capsys):
    csv = scenario_csv(tmp_path, "s_sanity_spin_z")
    params = tmp_path / "p.yaml"
    params.write_text(
        "attitude_sim:\n  ros__parameters:\n    inertia: [1, 0, 0, 0, 1, 0, 0, 0, 5]\n"
    )
    assert plot.main([str(csv), "--params-file", str(params)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "triangle inequality" in err
    assert plot.main([str(csv), "--scenario", str(tmp_path / "none.json")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_unreadable_bag_is_one_line_and_exit_2(tmp_path, capsys):
    bag = tmp_path / "run_bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("not: [a bag\n")
    assert plot.main([str(bag), "--output", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {bag}: "), err


def test_console_script_missing_file_exit_2():
    # the installed console script, as a user runs it (entry.plot → plot.main)
    exe = Path(sys.executable).with_name("plot")
    assert exe.exists(), "reinstall the package: scripts/setup_env.sh dev"
    res = subprocess.run([str(exe), "/nonexistent/run.csv"], capture_output=True, text=True,
                         timeout=60, check=False)
    assert res.returncode == 2
    assert res.stderr == "error: /nonexistent/run.csv: no such file or directory\n"
    assert res.stdout == ""


# ------------------------------------------------------- real bags, values out of range


def write_state_bag(path: Path, states, *, wrench=None, pose="/pose", twist="/twist") -> Path:
    """A bag of pose/twist pairs ``(stamp_ns, q_wxyz, omega_B)`` (and ``(stamp_ns, torque)``
    on /net_wrench if given), written with the bags writer."""
    from sdf_rotation_ros.bags import BagWriter

    with BagWriter(path) as w:
        for ns, q, omega in states:
            w.write_pose(pose, ns, "inertial", (q[1], q[2], q[3], q[0]))
            w.write_twist(twist, ns, "body", omega)
        for ns, torque in wrench or ():
            w.write_wrench("/net_wrench", ns, "body", (0.0, 0.0, 0.0), torque)
    return path


def spin_states(n: int = 20, rate: float = 0.3):
    """A spin about z at ``rate`` rad/s, sampled every 0.1 s: q = R(z, rate t)."""
    t0 = 1_700_000_000_000_000_000
    return [(t0 + k * 100_000_000, quat.from_axis_angle((0, 0, 1), rate * 0.1 * k),
             (0.0, 0.0, rate)) for k in range(n)]


@pytest.mark.parametrize("pose_topic", ["/pose", "pose"])
def test_bag_without_net_wrench_gives_attitude_and_rates(tmp_path, capsys, pose_topic):
    # the torque figure is optional: a bag of /pose and /twist only was refused before
    # ("no topic /net_wrench in the bag")
    bag = write_state_bag(tmp_path / "run", spin_states())
    out = tmp_path / "figs"
    assert plot.main([str(bag), "--output", str(out), "--pose-topic", pose_topic]) == 0, \
        capsys.readouterr().err
    assert sorted(p.name for p in out.glob("*.png")) == ["run_attitude.png", "run_rates.png"]
    run = plot.load_bag(str(bag), pose_topic=pose_topic, twist_topic="twist")
    assert run.torque_B is None
    assert np.allclose(run.t_s, 0.1 * np.arange(20), atol=1e-12)
    assert np.allclose(plot.euler_zyx(run.q_NB)[:, 2], 0.03 * np.arange(20), atol=1e-12)


def test_bag_with_net_wrench_still_gives_the_torque(tmp_path):
    states = spin_states()
    bag = write_state_bag(tmp_path / "run", states, wrench=[(states[2][0], (0.0, 0.0, 0.5))])
    run = plot.load_bag(str(bag))
    assert np.allclose(run.torque_t_s, [0.2]) and np.allclose(run.torque_B, [[0, 0, 0.5]])


BAD_VALUES = [  # (q_wxyz, omega_B, torque or None, words in the one-line error)
    ((1, 0, 0, 0), (1e308, 0, 0), None, "rad/s"),
    ((1, 0, 0, 0), (-1e308, 1e308, 0), None, "rad/s"),
    ((1, 0, 0, 0), (0, 0, 2e6), None, "rad/s"),
    ((0, 0, 0, 0), (0, 0, 0.3), None, "quaternion"),
    ((1e-200, 0, 0, 0), (0, 0, 0.3), None, "quaternion"),
    ((1, 0, 0, 0), (0, 0, 0.3), (1e308, -1e308, 0), "N m"),
    ((1, 0, 0, 0), (0, 0, 0.3), (math.nan, 0, 0), "N m"),
]


@pytest.mark.parametrize("q, omega, torque, words", BAD_VALUES)
def test_bag_values_out_of_range_are_one_line_and_exit_2(tmp_path, capsys, q, omega, torque,
                                                          words):
    states = spin_states()
    states[5] = (states[5][0], q, omega)
    wrench = [(states[0][0], (0.0, 0.0, 0.1))]
    if torque is not None:
        states[5] = spin_states()[5]
        wrench.append((states[7][0], torque))
    bag = write_state_bag(tmp_path / "bad", states, wrench=wrench)
    out = tmp_path / "figs"
    assert plot.main([str(bag), "--output", str(out), "--params-file", str(PARAMS)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {bag}: ") and words in err, err
    assert "t = 0.5 s" in err or "t = 0.7 s" in err, err
    assert not list(out.glob("*.png"))


@pytest.mark.parametrize("row, words", [
    ("0.1,1,0,0,0,1e308,0,0", "rad/s"),
    ("0.1,1,0,0,0,-1e308,1e308,1e308", "rad/s"),
    ("0.1,1e-200,0,0,0,0,0,0", "quaternion"),
    ("1e300,1,0,0,0,0,0,0", "time"),
])
def test_csv_values_out_of_range_are_one_line_and_exit_2(tmp_path, capsys, row, words):
    bad = tmp_path / "bad.csv"
    bad.write_text(f"t,qw,qx,qy,qz,wx,wy,wz\n0,1,0,0,0,0,0,0\n{row}\n")
    assert plot.main([str(bad), "--output", str(tmp_path), "--params-file", str(PARAMS)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and words in err, err
    assert "line 2" in err or "line 3" in err, err
    assert not list(tmp_path.glob("*.png"))


def test_run_data_refuses_what_cannot_be_drawn():
    t = np.array([0.0, 1.0])
    q = np.array([[1.0, 0, 0, 0], [1.0, 0, 0, 0]])
    with pytest.raises(plot.PlotError, match="rad/s"):
        plot.RunData(t, q, np.array([[0.0, 0, 0], [1e308, 0, 0]]))
    with pytest.raises(plot.PlotError, match="quaternion"):
        plot.RunData(t, np.zeros((2, 4)), np.zeros((2, 3)))
    # the bounds themselves are drawn
    plot.RunData(t, q * 1e-100, np.array([[0.0, 0, 0], [plot.MAX_RATE, 0, 0]]))


# ------------------------------------------------ where the figures sit (issue 20, item 6)

def package_imports() -> dict[str, set[str]]:
    """``{module: the package's modules it imports}`` for every module of the package,
    from its source (ast: nothing imported; relative imports resolved)."""
    import ast

    root = Path(__file__).resolve().parents[1] / "sdf_rotation_ros"
    files = {}
    for f in root.rglob("*.py"):
        parts = list(f.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        files[".".join(parts)] = f
    graph: dict[str, set[str]] = {}
    for mod, f in files.items():
        pkg = mod if f.name == "__init__.py" else mod.rsplit(".", 1)[0]
        out = set()
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = pkg.split(".")[:len(pkg.split(".")) - (node.level - 1)] \
                    if node.level else []
                head = ".".join([*base, *([node.module] if node.module else [])])
                names = [head, *(f"{head}.{a.name}" for a in node.names)]
            else:
                continue
            for name in names:
                n = name
                while n and n not in files:  # the longest module the name names
                    n = n.rsplit(".", 1)[0] if "." in n else ""
                if n and n != mod:
                    out.add(n)
        graph[mod] = out
    return graph


def test_the_figures_sit_below_the_command_line_tools():
    """tools/plot and tools/plot_devices imported each other (issue 20): the device and
    campaign figures are now modules below the tools, which import no tool, and only
    entry.py imports tools/plot (whose one tool import is the scenario reader)."""
    graph = package_imports()
    below = ["sdf_rotation_ros.figures", "sdf_rotation_ros.figures.common",
             "sdf_rotation_ros.figures.devices", "sdf_rotation_ros.montecarlo.figures"]
    for mod in below:
        assert mod in graph, mod
        assert not [m for m in graph[mod] if m.startswith("sdf_rotation_ros.tools")], mod
    plot_tools = {m for m in graph["sdf_rotation_ros.tools.plot"]
                  if m.startswith("sdf_rotation_ros.tools.")}
    assert plot_tools == {"sdf_rotation_ros.tools.scenario"}
    assert sorted(m for m, imports in graph.items()
                  if "sdf_rotation_ros.tools.plot" in imports) == ["sdf_rotation_ros.entry"]
    assert {m for m in graph["sdf_rotation_ros.tools.montecarlo"]
            if m.startswith("sdf_rotation_ros.tools.")} == set()
    # the plot modules are in no import circle with one another
    plotting = ["sdf_rotation_ros.tools.plot", *below]
    for a in plotting:
        for b in plotting:
            assert not (b in graph[a] and a in graph[b]), (a, b)
