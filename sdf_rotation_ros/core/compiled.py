"""Which implementation of :mod:`.formulas` runs: compiled by numba, or interpreted.

:func:`steppers` gives the single-body loops (``rigid_steps``, ``rigid_runs``,
``gyro_steps``, and the gyrostat's ``wheel_plan``, ``wheels_now`` and ``gyro_omega_dot`` at
events): numba's
compilation of :mod:`.formulas` (``cache=True``, fastmath off, so the bits follow the
source's operation order) when numba imports, the same functions interpreted otherwise
(5–10× slower; ``SDF_ROTATION_INTERPRETED=1`` forces it, for comparisons).

The machine code is cached on disk: in ``core/__pycache__`` when the package directory is
writable, else in a private directory of the user (``$XDG_CACHE_HOME`` or
``~/.cache``, ``sdf_rotation_ros/numba``, created 0700 and checked to be the user's own and
closed to others; numba's ``NUMBA_CACHE_DIR`` is set to it unless already set). With no
usable location the functions compile at each start. A cold cache compiles once, saying
so on stderr ("compiling the physics once (~N s)").

Nothing here imports :mod:`.kernel` or :mod:`.kernel_numba`; they import :mod:`.formulas`
(and :func:`cache_dir_ready`) from below.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import os
import stat
import sys
import tempfile
import time
import types
from pathlib import Path

import numpy as np

from . import formulas

COMPILE_ESTIMATE_S = 15  # a cold compile of the loops on this project's reference machine
ENV_INTERPRETED = "SDF_ROTATION_INTERPRETED"
_CORE_DIR = Path(__file__).resolve().parent
_LOOPS = ("wheel_plan", "wheels_now", "gyro_omega_dot", "rigid_steps", "rigid_runs",
          "gyro_steps")
# the loops' argument types (compiled eagerly, so that a start-up pays the compile or the
# cache load, never the first step)
_SIGNATURES = {
    "rigid_steps": "(int64, UniTuple(float64, 7), float64, float64, float64, float64, "
                   "float64, float64, float64, float64)",
    "rigid_runs": "(int64, int64, UniTuple(float64, 7), float64, float64, float64, "
                  "float64, float64, float64, float64, float64, float64[:, ::1])",
    "gyro_steps": "(int64, int64, float64, float64[::1], float64[::1], int64[::1], "
                  "float64[:, ::1], int64[:, ::1], float64[::1], float64[:, ::1], "
                  "float64[:, ::1])",
    "wheel_plan": "(float64[::1], float64[::1], float64[:, ::1], int64[:, ::1], "
                  "float64[::1], int64[::1])",
    "wheels_now": "(float64[::1], float64[::1], int64[::1], float64[:, ::1], "
                  "float64[:, ::1])",
    "gyro_omega_dot": "(float64, float64, float64, float64, float64[::1], float64[::1], "
                      "int64[::1], float64[:, ::1], float64[::1], float64[:, ::1])",
}
_IMPL: dict[str, types.SimpleNamespace] = {}  # "steppers": the one chosen at first use


def _writable(path: Path) -> bool:
    try:
        path.mkdir(exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def private_cache_dir() -> Path | None:
    """The user's private numba cache directory (created 0700; None when it cannot be
    made, is not the user's own, or is open to group or others)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                             ".cache")
    path = Path(base) / "sdf_rotation_ros" / "numba"
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        path.mkdir(mode=0o700, exist_ok=True)
        st = path.lstat()
        if (not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid()
                or stat.S_IMODE(st.st_mode) & 0o077):
            return None
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return None
    return path


def cache_dir_ready() -> Path | None:
    """Where numba caches this package's compiled code (``NUMBA_CACHE_DIR`` set to the
    private directory when the package's ``__pycache__`` is not writable and the user set
    none); None: in the package tree (numba's default) or nowhere."""
    import numba

    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        return Path(given)
    if _writable(_CORE_DIR / "__pycache__"):
        return None
    path = private_cache_dir()
    if path is not None:
        os.environ["NUMBA_CACHE_DIR"] = str(path)
        numba.config.CACHE_DIR = str(path)
    return path


def source_digest() -> str:
    """sha256 of the sources the compiled code is made of (formulas and this module)."""
    h = hashlib.sha256()
    for mod in (formulas, sys.modules[__name__]):
        h.update(inspect.getsource(mod).encode())
    return h.hexdigest()


def rebind(module: types.ModuleType, names: tuple[str, ...], overrides: dict,
           wrap=None) -> types.SimpleNamespace:
    """Copies of ``module``'s functions ``names`` sharing one globals dict (the module's,
    with ``overrides``), so that they call each other's copies; each copy passed through
    ``wrap`` (numba's decorator) when given, in the order of ``names`` (callees first)."""
    g = {**module.__dict__, **overrides}
    out = types.SimpleNamespace()
    for name in names:
        fn = getattr(module, name)
        copy = types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__)
        copy.__qualname__ = fn.__qualname__
        copy.__module__ = fn.__module__
        if wrap is not None:
            copy = wrap(name, copy)
        g[name] = copy
        setattr(out, name, copy)
    return out


_HELPERS = ("orbit_positions", "to_body", "gravity_gradient_torque", "magnetic_torque",
            "gyro_rates", "gyro_step",
            "wheel_materialise", "principal_rates", "rigid_step")


def _compile() -> types.SimpleNamespace:
    from numba import njit

    cache_dir = cache_dir_ready()
    stamp_dir = cache_dir if cache_dir is not None else _CORE_DIR / "__pycache__"
    stamp = stamp_dir / "formulas.compiled.stamp"
    digest = f"{source_digest()} numba {__import__('numba').__version__}"
    try:
        cold = stamp.read_text(encoding="ascii") != digest
    except OSError:
        cold = True
    if cold:
        print(f"sdf_rotation_ros: compiling the physics once (~{COMPILE_ESTIMATE_S} s; "
              "cached for the next start)", file=sys.stderr, flush=True)
    t0 = time.perf_counter()

    def wrap(name, fn):
        if name not in _SIGNATURES:
            return njit(inline="always", fastmath=False)(fn)
        try:
            disp = njit(cache=True, fastmath=False)(fn)
        except RuntimeError:  # "cannot cache function …: no locator available"
            disp = njit(cache=False, fastmath=False)(fn)
        if cold:  # numba's index watches formulas.py only, not this module
            try:
                disp._cache.flush()
            except (AttributeError, OSError):
                pass
        disp.compile(_SIGNATURES[name])
        disp.disable_compile()  # other argument types: a TypeError, not a new compile
        return disp

    impl = rebind(formulas, _HELPERS + _LOOPS, {"math": math, "np": np}, wrap)
    impl.backend = "numba"
    impl.compile_s = time.perf_counter() - t0
    if cold:  # written whole or not at all (processes may start together)
        try:
            tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}.tmp")
            tmp.write_text(digest, encoding="ascii")
            os.replace(tmp, stamp)
        except OSError:
            pass
    return impl


def steppers() -> types.SimpleNamespace:
    """``rigid_steps``, ``gyro_steps``, ``wheel_plan``, ``wheels_now`` and
    ``gyro_omega_dot`` of :mod:`.formulas`, compiled when numba imports (``backend``:
    "numba" or "interpreted")."""
    impl = _IMPL.get("steppers")
    if impl is None:
        if os.environ.get(ENV_INTERPRETED, "") in ("", "0"):
            try:
                impl = _compile()
            except ImportError:  # no numba: the same source, interpreted
                impl = None
        if impl is None:
            impl = types.SimpleNamespace(**{name: getattr(formulas, name) for name in _LOOPS},
                                         backend="interpreted", compile_s=0.0)
        _IMPL["steppers"] = impl
    return impl


__all__ = ["cache_dir_ready", "private_cache_dir", "rebind", "source_digest", "steppers"]
