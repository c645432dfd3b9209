#!/usr/bin/env bash
# Generate the ROS 2 message packages that PyPI has no wheel of and install them into .venv:
# simulation_interfaces (interfaces/simulation_interfaces, the definitions of release 1.5.1)
# and tf2_msgs (interfaces/tf2_msgs, the Jazzy release 0.36.4).
# Usage: scripts/build_interfaces.sh   (scripts/setup_env.sh calls it; .venv must exist).
# Cached per package: does nothing for a package while .venv/.interfaces-stamp-<pkg> matches
# the hash of its definitions, this script and the requirements; otherwise installs
# requirements-interfaces.txt and runs cmake + make -j2 in .venv/build/<pkg> (about 80 s
# for simulation_interfaces, 40 s for tf2_msgs, on 2 cores).
# Touches nothing outside .venv (and apt packages, as root, when cmake or gcc is missing).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=$PWD/.venv
packages=(simulation_interfaces tf2_msgs)

if [ ! -x "$venv/bin/python" ]; then
  echo "no .venv: run scripts/setup_env.sh first" >&2
  exit 1
fi
# One set-up at a time: take .venv/.setup-lock unless the caller (setup_env.sh) holds it on fd 9.
if ! { true >&9; } 2>/dev/null; then
  exec 9> "$venv/.setup-lock"
fi
flock 9

# The generated libraries link against requirements.txt's ROS runtime: a change there rebuilds.
want_of() {
  { (cd "$PWD/interfaces/$1" && find . -type f -print0 | LC_ALL=C sort -z | xargs -0 sha256sum)
    sha256sum scripts/build_interfaces.sh requirements-interfaces.txt requirements.txt
  } | sha256sum | cut -c1-16
}
stale=()
for pkg in "${packages[@]}"; do
  if [ "$(cat "$venv/.interfaces-stamp-$pkg" 2>/dev/null)" != "$(want_of "$pkg")" ] ||
     [ ! -f "$venv/share/ament_index/resource_index/packages/$pkg" ]; then
    stale+=("$pkg")
  fi
done
[ ${#stale[@]} -gt 0 ] || exit 0
echo "building ${stale[*]} into .venv (about a minute and a half)" >&2

# Build tools: on a fresh Debian machine install what is missing when we may (root).
missing=()
for tool in cmake make gcc g++; do
  command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
done
py_include=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
[ -f "$py_include/Python.h" ] || missing+=(python3-dev)
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && apt-get install -y -qq "${missing[@]}" >/dev/null
  else
    echo "cannot build $pkg: install ${missing[*]}" >&2
    exit 1
  fi
fi

scripts/pip_install.sh -r requirements-interfaces.txt

# The wheels' exported CMake files name the include directories of the Python that built
# them (/opt/python/cp3XX-cp3XX/...); point them at this venv's Python and numpy instead.
"$venv/bin/python" - "$venv/share" <<'EOF'
import re
import sys
import sysconfig
from pathlib import Path

import numpy

py_include = sysconfig.get_paths()["include"]
np_include = numpy.get_include()
baked = [(re.compile(r"/opt/python/[^/;\"\s]+/lib/python3\.\d+/site-packages/numpy/[\w/]*include"),
          np_include),
         (re.compile(r"/opt/python/[^/;\"\s]+/include/python3\.\d+"), py_include)]
for path in Path(sys.argv[1]).rglob("*.cmake"):
    text = path.read_text()
    new = text
    for pattern, actual in baked:
        new = pattern.sub(lambda _m, actual=actual: actual, new)
    if new != text:
        path.write_text(new)
EOF

for pkg in "${stale[@]}"; do
  src=$PWD/interfaces/$pkg
  build=$venv/build/$pkg
  stamp=$venv/.interfaces-stamp-$pkg
  log=$venv/build/$pkg.log
  # A rebuild first removes what the previous build installed (a definition may be gone).
  if [ -f "$build/install_manifest.txt" ]; then
    tr '\n' '\0' < "$build/install_manifest.txt" | xargs -0 rm -f
  fi
  rm -rf "$build" "$stamp"
  mkdir -p "$build"
  # Only the venv's ROS: no sourced ROS install or workspace takes part. No CMAKE_BUILD_TYPE,
  # as colcon's default: compiling unoptimised costs less CPU; the wire format is the same.
  env -u PYTHONPATH -u COLCON_PREFIX_PATH AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv" \
      PATH="$venv/bin:$PATH" bash -c '
    set -euo pipefail
    cmake -S "$1" -B "$2" -DCMAKE_INSTALL_PREFIX="$3" \
          -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$3/bin/python"
    make -C "$2" -j2 install' bash "$src" "$build" "$venv" > "$log" 2>&1 || {
    tail -n 40 "$log" >&2
    echo "building $pkg failed; full log: $log" >&2
    exit 1
  }
  want_of "$pkg" > "$stamp"
done
