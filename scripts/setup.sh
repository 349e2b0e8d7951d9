#!/usr/bin/env bash
# Set up everything the project needs, on a fresh machine or again (idempotent).
#
#   scripts/setup.sh            # install (if needed) and build
#   scripts/setup.sh --force    # re-install the Python environment too
#
# With ROS 2 Jazzy from apt already sourced (`source /opt/ros/jazzy/setup.bash`),
# it uses that ROS and only builds the workspace. Otherwise it creates .venv from
# the PyPI ros-jazzy-* wheels plus the project's Python dependencies (versions in
# constraints.txt), repairs the wheels' CMake exports (ARCHITECTURE section 8) and
# builds with colcon. Afterwards `source scripts/env.sh` gives a shell everything.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
FORCE=0
[ "${1:-}" = "--force" ] && FORCE=1

say() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] ERROR: %s\n' "$*" >&2; exit 1; }

need_tool() {  # tool, what to install
  command -v "$1" >/dev/null 2>&1 || die "'$1' not found: install $2 (e.g. apt-get install $2)"
}
need_tool cmake cmake
need_tool cc gcc
need_tool c++ g++
need_tool make make

if [ "${ROS_DISTRO:-}" = "jazzy" ] && command -v ros2 >/dev/null 2>&1; then
  MODE=apt
  say "using the sourced ROS 2 Jazzy ($(command -v ros2))"
  need_tool colcon python3-colcon-common-extensions
  PY="$(command -v python3)"
  for mod in numpy scipy yaml jsbsim pymavlink pymap3d mcap matplotlib pytest; do
    "$PY" -c "import $mod" 2>/dev/null || die "python module '$mod' missing: pip install -r requirements.txt -c constraints.txt (or the python3-* apt package)"
  done
else
  MODE=venv
  PY311=""
  for cand in python3.11 python3; do
    if command -v "$cand" >/dev/null 2>&1 && \
       [ "$("$cand" -c 'import sys; print("%d.%d" % sys.version_info[:2])')" = "3.11" ]; then
      PY311="$(command -v "$cand")"; break
    fi
  done
  [ -n "$PY311" ] || die "Python 3.11 not found: the ros-jazzy-* wheels are built for CPython 3.11 (install python3.11, or ROS 2 Jazzy from apt and source it)"
  "$PY311" -c 'import venv, ensurepip' 2>/dev/null || die "Python venv module missing: install python3.11-venv"

  stamp="$VENV/.requirements.sha256"
  want="$(cat "$ROOT/requirements-ros.txt" "$ROOT/requirements.txt" "$ROOT/constraints.txt" | sha256sum | cut -d' ' -f1)"
  if [ "$FORCE" = 1 ] || [ ! -x "$VENV/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    if [ ! -x "$VENV/bin/python" ]; then
      say "creating $VENV with $PY311"
      "$PY311" -m venv "$VENV"
    fi
    say "installing ROS 2 Jazzy wheels and Python packages (requirements-ros.txt, requirements.txt; pinned by constraints.txt)"
    "$VENV/bin/python" -m pip install --quiet "pip==26.3"
    "$VENV/bin/python" -m pip install --quiet -r "$ROOT/requirements-ros.txt" -r "$ROOT/requirements.txt" -c "$ROOT/constraints.txt"
    echo "$want" > "$stamp"
  else
    say "Python environment up to date ($VENV)"
  fi
  PY="$VENV/bin/python"

  # The wheels' CMake exports name the build machine's Python and numpy include
  # dirs; point them at this venv's (ARCHITECTURE section 8).
  py_inc="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  np_inc="$("$PY" -c 'import numpy; print(numpy.get_include())')"
  bad_py='/opt/python/cp311-cp311/include/python3.11'
  bad_np='/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include'
  mapfile -t files < <(grep -rlF -e "$bad_py" -e "$bad_np" "$VENV/share" --include='*.cmake' 2>/dev/null || true)
  if [ "${#files[@]}" -gt 0 ]; then
    say "repairing include paths in ${#files[@]} CMake export files"
    sed -i -e "s#$bad_np#$np_inc#g" -e "s#$bad_py#$py_inc#g" "${files[@]}"
  fi

  export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  export PATH="$VENV/bin:$PATH"
  export LD_LIBRARY_PATH="$VENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
fi

say "building the workspace with colcon ($MODE)"
cd "$ROOT"
log="$ROOT/log/setup-colcon.log"
mkdir -p "$ROOT/log"
if ! colcon --log-base "$ROOT/log" build \
      --base-paths "$ROOT" --build-base "$ROOT/build" --install-base "$ROOT/install" \
      --event-handlers console_direct- console_cohesion- summary+ \
      --cmake-args -DPython3_EXECUTABLE="$PY" -DBUILD_TESTING=OFF >"$log" 2>&1; then
  tail -n 40 "$log" >&2
  die "colcon build failed (full log: $log)"
fi
tail -n 3 "$log"
say "done: 'source scripts/env.sh' to use it"
