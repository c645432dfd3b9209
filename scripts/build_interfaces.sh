#!/usr/bin/env bash
# Generate the ROS 2 message packages that PyPI has no wheel of and install them into .venv:
# simulation_interfaces (interfaces/simulation_interfaces, the definitions of release 1.5.1)
# and tf2_msgs (interfaces/tf2_msgs, the Jazzy release 0.36.4).
# Usage: scripts/build_interfaces.sh   (scripts/setup_env.sh calls it; .venv must exist).
# Cached: does nothing while .venv/.interfaces-stamp matches the hash of the definitions, the
# build files, this script and the requirements; otherwise installs requirements-interfaces.txt
# and builds both packages in one cmake configure (interfaces/CMakeLists.txt: only the C and
# Python generators rclpy uses) with make -j$(nproc) in .venv/build/interfaces, printing its
# progress every 10 s. Touches nothing outside .venv (and apt packages, as root, when cmake or
# gcc is missing).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=$PWD/.venv
packages=(simulation_interfaces tf2_msgs)
# "k/n" of the caller's steps (setup_env.sh), shown before this script's lines.
step=${SETUP_STEP:+set-up $SETUP_STEP: }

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
want=$({ (cd interfaces && find . -type f -print0 | LC_ALL=C sort -z | xargs -0 sha256sum)
         sha256sum scripts/build_interfaces.sh requirements-interfaces.txt requirements.txt
       } | sha256sum | cut -c1-16)
stamp=$venv/.interfaces-stamp
fresh=1
[ "$(cat "$stamp" 2>/dev/null)" = "$want" ] || fresh=0
for pkg in "${packages[@]}"; do
  [ -f "$venv/share/ament_index/resource_index/packages/$pkg" ] || fresh=0
done
[ "$fresh" = 1 ] && exit 0

jobs=$(nproc 2>/dev/null || echo 2)
. scripts/progress.sh
generation_started=$(date +%s)
# The times: README, "Two commands" (measured on 2 cores shared with other work).
echo "${step}generating ${packages[*]} into .venv with $jobs jobs (2½-4 min measured on 2" \
     "cores shared with other work, load average 6-9; roughly 1-1½ min expected on 2" \
     "idle ones)" >&2

# Build tools: on a fresh Debian machine install what is missing when we may (root).
missing=()
for tool in cmake make gcc g++; do
  command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
done
py_include=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
[ -f "$py_include/Python.h" ] || missing+=(python3-dev)
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "  1/3 installing ${missing[*]} (apt-get)" >&2
    apt-get update -qq && apt-get install -y -qq "${missing[@]}" >/dev/null
  else
    echo "cannot build ${packages[*]}: install ${missing[*]}" >&2
    exit 1
  fi
fi

build=$venv/build/interfaces
log=$venv/build/interfaces.log
# A rebuild first removes what the previous build installed (a definition may be gone), also
# the per-package builds (.venv/build/<pkg>) of earlier versions of this script.
previous=("$build" "${packages[@]/#/$venv/build/}")
for dir in "${previous[@]}"; do
  if [ -f "$dir/install_manifest.txt" ]; then
    tr '\n' '\0' < "$dir/install_manifest.txt" | xargs -0 rm -f
  fi
done
rm -rf "${previous[@]}" "$stamp" "$venv"/.interfaces-stamp-* "$venv"/build/*.log
mkdir -p "$build"
: > "$log"
echo "  1/3 the rosidl generators (requirements-interfaces.txt)" >&2
with_progress "installing the rosidl wheels" "$log" 0 "" \
  scripts/pip_install.sh -r requirements-interfaces.txt || exit 1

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

# Only the venv's ROS: no sourced ROS install or workspace takes part.
in_venv=(env -u PYTHONPATH -u COLCON_PREFIX_PATH AMENT_PREFIX_PATH="$venv"
         CMAKE_PREFIX_PATH="$venv" PATH="$venv/bin:$PATH")

echo "  2/3 cmake configure, both packages at once (about 15 s)" >&2
# No CMAKE_BUILD_TYPE, as colcon's default: compiling unoptimised costs less CPU; the wire
# format is the same.
with_progress configuring "$log" 0 "" "${in_venv[@]}" \
  cmake -S "$PWD/interfaces" -B "$build" -DCMAKE_INSTALL_PREFIX="$venv" \
        -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$venv/bin/python" || exit 1
# The files to compile: one rule each in the generated makefiles.
total=$(find "$build" -name build.make -exec grep -h '^[^ #]*\.o: ' {} + | cut -d: -f1 |
        sort -u | wc -l)
echo "  3/3 generating, compiling ($total C/C++ files, $jobs jobs) and installing" >&2
with_progress "files compiled" "$log" "$total" '] Building C' "${in_venv[@]}" \
  make -C "$build" -j"$jobs" install || exit 1
# their bytecode, as pip_install.sh has the wheels' written (PYTHONDONTWRITEBYTECODE=1)
"$venv/bin/python" -m compileall -q -j "$jobs" "${packages[@]/#/$("$venv/bin/python" -c \
  'import sysconfig; print(sysconfig.get_path("purelib"))')/}" >/dev/null
echo "$want" > "$stamp"
echo "${step}${packages[*]} generated in $(($(date +%s) - generation_started)) s; set-up done," \
     "$(progress_elapsed) in all" >&2
