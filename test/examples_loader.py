"""Load an example script of ``examples/`` as a module, with no ROS import of its own, and
check that one imports no ROS (for the ROS-free tests of the examples, and re-exported by
fsw_helpers for the node tests)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType


def load_example(path: Path) -> ModuleType:
    """The example script ``path`` as a module (named as its file), its directory on
    sys.path for its sibling modules."""
    sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_without_ros(path: Path) -> subprocess.CompletedProcess:
    """Load ``path`` (not as __main__) in a fresh interpreter and list the ROS or package
    modules it imported: exit status 1 and the list on stdout when there is any."""
    code = ("import runpy, sys; runpy.run_path(sys.argv[1], run_name='fsw'); "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'sdf_rotation_ros', 'rosidl_runtime_py')); print(bad); "
            "sys.exit(1 if bad else 0)")
    return subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                          text=True, timeout=60, check=False)
