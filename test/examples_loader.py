"""Load an example script of ``examples/`` as a module, with no ROS import of its own (for
the ROS-free tests of the examples, and re-exported by fsw_helpers for the node tests)."""

from __future__ import annotations

import importlib.util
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
