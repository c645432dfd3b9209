#!/usr/bin/env bash
# `pip install ARGS` into .venv, through uv when it can be had: uv installs the ~90 wheels of
# requirements-dev.txt in about 8 s where pip takes about 90 s (measured on a fresh venv with
# empty caches), which is most of a clean CI run's set-up. Falls back to pip (offline, or a
# platform without a uv wheel). Usage: scripts/pip_install.sh -r requirements.txt | -e . ...
# Both write the installed modules' bytecode (uv only when asked: --compile-bytecode), which
# a machine with PYTHONDONTWRITEBYTECODE=1 never writes by itself: without it every Python
# process recompiles numpy, numba, rclpy … at import (1.2 s of CPU per start measured here).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=$PWD/.venv
if [ ! -x "$venv/bin/uv" ]; then
  "$venv/bin/python" -m pip install -q --disable-pip-version-check 'uv>=0.5' \
    2> >(grep -v '^WARNING: Location' >&2) || true
fi
if [ -x "$venv/bin/uv" ]; then
  exec "$venv/bin/uv" pip install -q --compile-bytecode --python "$venv/bin/python" "$@"
fi
exec "$venv/bin/python" -m pip install -q --disable-pip-version-check "$@" \
  2> >(grep -v '^WARNING: Location' >&2)
