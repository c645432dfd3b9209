"""One formulation of the physics (issue 20): core/formulas.py is the one source of the
per-step arithmetic, compiled by core/compiled.py (numba, cached on disk) and the same
functions interpreted without numba; no ROS.

Measured here: the interpreted and the compiled single-body paths give the same bits
(fastmath off, one source); the batch kernel's backends take their formulas from the same
module (no kernel <-> kernel_numba circle); a read-only package directory caches the
machine code in a private directory of the user, compiling once with a line on stderr.
"""

from __future__ import annotations

import ast
import os
import stat
import subprocess
import sys

import pytest

from sdf_rotation_ros.core import compiled, formulas, kernel

from reference import REPO

CORE = REPO / "sdf_rotation_ros" / "core"

# A microsat run through the Simulator: wheel commands (one clipped, rw_b driven into its
# speed limit), gravity gradient, sensors, a set state and a torque; then a rigid body.
RUN = r"""
import sys
from sdf_rotation_ros.config import build_config, default_values, load_params_file
from sdf_rotation_ros.core import compiled
from sdf_rotation_ros.simulator import Simulator
print("backend", compiled.steppers().backend)
v = load_params_file(sys.argv[1])
v["wheels.rw_b.initial_speed"] = 628.0
sim = Simulator(build_config(v))
sim.start(0)
for names, eff in [(["rw_a"], [0.0015]), (["rw_b", "rw_c"], [0.002, -0.005]),
                   (["rw_a", "rw_d"], [-0.001, 0.0007])]:
    sim.wheel_command(sim.time_ns, "wheels", names, eff, stamp_ns=sim.time_ns)
    s = sim.step(777)
    print(repr((s[-1].q_NB, s[-1].omega_B, s[-1].wheels, sim.omega_dot_B())))
sim.set_state((1.0, 0.0, 0.0, 0.0), (0.01, -0.02, 0.03))
sim.command(sim.time_ns, "wrench", "body", (0.0, 0.0, 0.0), (1e-4, 0.0, -2e-4),
            stamp_ns=sim.time_ns)
sim.step(1001)
print(repr((sim.state(), sim.wheels(), sorted(sim.snapshot().items()))))
print(repr([(r.stamp_ns, r) for r in sim.take_readings()][-3:]))
rigid = Simulator(build_config({**default_values(), "initial_angular_velocity": [0.3, -0.2, 0.5],
                                "inertia": [8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4]}))
rigid.start(0)
rigid.command(0, "wrench", "", (0.0, 0.0, 0.0), (0.1, -0.2, 0.05), stamp_ns=0)
rigid.step(3000)
print(repr(rigid.state()))
"""


def _run(env_extra: dict[str, str], code: str = RUN, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), **env_extra}
    return subprocess.run([sys.executable, "-c", code, *args], check=False,
                          capture_output=True, text=True, timeout=600, env=env)


def test_the_interpreted_formulas_give_the_compiled_bits():
    """The same source, with and without numba: every state, wheel, counter and sensor
    reading of the run is equal (the comparison is of their repr: every bit)."""
    microsat = str(REPO / "config" / "microsat.yaml")
    fast = _run({compiled.ENV_INTERPRETED: "0"}, RUN, microsat)
    slow = _run({compiled.ENV_INTERPRETED: "1"}, RUN, microsat)
    assert fast.returncode == 0 and slow.returncode == 0, fast.stderr + slow.stderr
    assert fast.stdout.splitlines()[0] == "backend numba"
    assert slow.stdout.splitlines()[0] == "backend interpreted"
    assert fast.stdout.splitlines()[1:] == slow.stdout.splitlines()[1:]
    assert len(fast.stdout.splitlines()) == 7


def _imports(path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            out |= {node.module} if node.module else {a.name for a in node.names}
    return out


def test_the_batch_kernel_and_the_single_body_path_share_the_formulas():
    """kernel (numpy) and kernel_numba take formulas.py's functions (their code objects),
    kernel_numba no longer imports kernel (the circle is gone), and the single-body
    propagators call formulas' loops; no unrolled copy of the stages is left."""
    assert kernel._gyro_step.__code__ is formulas.gyro_step.__code__
    assert kernel._rigid_step.__code__ is formulas.rigid_step.__code__
    assert "kernel" not in _imports(CORE / "kernel_numba.py")
    assert "formulas" in _imports(CORE / "kernel_numba.py")
    assert not ({"kernel", "kernel_numba"} & (_imports(CORE / "compiled.py")
                                             | _imports(CORE / "formulas.py")))
    gyro = (CORE / "gyrostat.py").read_text()
    # the general path's (Gyrostat.derivative, with friction and sources), not 8 stages
    assert gyro.count("k00 * rx + k01 * ry + k02 * rz") == 1
    assert "cx = 2.0 * (sz *" not in gyro  # the gravity gradient: formulas' only


READ_ONLY = r"""
import sys
from pathlib import Path
from sdf_rotation_ros.core import compiled
compiled._writable = lambda path: False  # the package's __pycache__ is read-only
impl = compiled.steppers()
print("backend", impl.backend, "cache", compiled.cache_dir_ready())
done, y, _ = impl.rigid_steps(10, (1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3), 0.0, 0.0, 0.0,
                              0.1, -0.2, 0.3, 0.01, float("inf"))
print("steps", done, repr(y))
"""


@pytest.mark.skipif(compiled.steppers().backend != "numba", reason="numba not installed")
def test_a_read_only_install_caches_in_a_private_user_directory(tmp_path):
    """First start: "compiling the physics once" on stderr, the cache in
    $XDG_CACHE_HOME/sdf_rotation_ros/numba (0700, the user's); second start: from that
    cache, silently, the same bits."""
    env = {"XDG_CACHE_HOME": str(tmp_path), "NUMBA_CACHE_DIR": ""}
    first = _run(env, READ_ONLY)
    assert first.returncode == 0, first.stderr
    cache = tmp_path / "sdf_rotation_ros" / "numba"
    assert f"backend numba cache {cache}" in first.stdout
    assert "compiling the physics once" in first.stderr
    st = cache.stat()
    assert stat.S_IMODE(st.st_mode) == 0o700 and st.st_uid == os.getuid()
    assert any(p.suffix == ".nbi" for p in cache.rglob("*")), list(cache.rglob("*"))
    second = _run(env, READ_ONLY)
    assert second.returncode == 0, second.stderr
    assert "compiling" not in second.stderr
    assert second.stdout == first.stdout


def test_a_cache_directory_open_to_others_is_not_used(tmp_path, monkeypatch):
    """Cached machine code is code: a directory group or others can write into is refused
    (no cache rather than someone else's)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    path = tmp_path / "sdf_rotation_ros" / "numba"
    path.mkdir(parents=True)
    path.chmod(0o777)
    assert compiled.private_cache_dir() is None
    path.chmod(0o700)
    assert compiled.private_cache_dir() == path


def test_a_compiled_loop_is_compiled_once_for_its_signature():
    """The loops are compiled for their signatures at start-up (the start pays, not the
    first step); other argument types are converted to them, never compiled again."""
    impl = compiled.steppers()
    if impl.backend != "numba":
        pytest.skip("numba not installed")
    a = impl.rigid_steps(3, (1, 0, 0, 0, 0, 0, 1), 0, 0, 0, 0, 0, 0, 0.01, 1.0)
    b = impl.rigid_steps(3, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), 0.0, 0.0, 0.0, 0.0, 0.0,
                         0.0, 0.01, 1.0)
    assert a == b and a[0] == 3
    assert len(impl.rigid_steps.signatures) == len(impl.gyro_steps.signatures) == 1
    with pytest.raises(TypeError):
        impl.rigid_steps(3, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                         0.01, 1.0)


def test_the_issue_20_benchmark_runs():
    """bench/one_formulation.py --quick (no baseline tree): every row printed; no time is
    asserted."""
    res = subprocess.run([sys.executable, str(REPO / "bench" / "one_formulation.py"),
                          "--quick", "--baseline", ""], check=False, capture_output=True,
                         text=True, timeout=900, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert res.returncode == 0, res.stdout + res.stderr
    for row in ("Simulator alone, all microsat devices", "Simulator alone, no devices",
                "microsat gyrostat, without a magnetorquer dipole",
                "microsat gyrostat, with a magnetorquer dipole", "propagate microsat, bag"):
        assert row in res.stdout, res.stdout
