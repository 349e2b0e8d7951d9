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

# Headless Chromium and its driver from Debian's packages: the web console's browser
# test (tests/integration/test_console.py, docs/console.md) drives /usr/bin/chromium.
if ! command -v chromium >/dev/null 2>&1 || ! command -v chromedriver >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    say "installing chromium and chromium-driver (apt-get) for the console's browser test"
    { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium chromium-driver; } >/dev/null \
      || { [ "${CI:-}" = true ] && die "apt-get install chromium chromium-driver failed"; \
           say "WARNING: chromium not installed: the console's browser test will be skipped"; }
  else
    say "chromium / chromedriver missing (as root: apt-get install chromium chromium-driver): the console's browser test will be skipped"
  fi
fi

# The ros-jazzy-* wheels' CMake exports name the build machine's Python and numpy include
# dirs; point them at this interpreter's (ARCHITECTURE section 8). Run in both modes: a
# "sourced Jazzy" may be this very venv (source scripts/env.sh), or an overlay of wheels.
repair_cmake_exports() {  # python, prefix...
  local py="$1"; shift
  local py_inc np_inc bad_py bad_np prefix
  py_inc="$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
  np_inc="$("$py" -c 'import numpy; print(numpy.get_include())')"
  bad_py='/opt/python/cp311-cp311/include/python3.11'
  bad_np='/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include'
  for prefix in "$@"; do
    [ -d "$prefix/share" ] || continue
    mapfile -t files < <(grep -rlF -e "$bad_py" -e "$bad_np" "$prefix/share" --include='*.cmake' 2>/dev/null || true)
    [ "${#files[@]}" -gt 0 ] || continue
    if [ -w "${files[0]}" ]; then
      say "repairing include paths in ${#files[@]} CMake export files under $prefix"
      sed -i -e "s#$bad_np#$np_inc#g" -e "s#$bad_py#$py_inc#g" "${files[@]}"
    else
      say "WARNING: ${#files[@]} CMake export files under $prefix name $bad_py (not writable: the build may fail)"
    fi
  done
}

SKIP=()
if [ "${ROS_DISTRO:-}" = "jazzy" ] && command -v ros2 >/dev/null 2>&1; then
  MODE=apt
  say "using the sourced ROS 2 Jazzy ($(command -v ros2))"
  # vendor/tf2_msgs stands in for tf2_msgs only where ROS has none (the pip wheels)
  ros2 pkg prefix tf2_msgs >/dev/null 2>&1 && SKIP=(--packages-skip tf2_msgs)
  need_tool colcon python3-colcon-common-extensions
  PY="$(command -v python3)"
  for mod in numpy scipy yaml jsbsim pymavlink pymap3d mcap matplotlib pytest; do
    "$PY" -c "import $mod" 2>/dev/null || die "python module '$mod' missing: pip install -r requirements.txt -c constraints.txt (or the python3-* apt package)"
  done
  IFS=: read -r -a prefixes <<< "${AMENT_PREFIX_PATH:-}"
  repair_cmake_exports "$PY" ${prefixes[@]+"${prefixes[@]}"}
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

  repair_cmake_exports "$PY" "$VENV"

  export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  export PATH="$VENV/bin:$PATH"
  export LD_LIBRARY_PATH="$VENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
fi

cd "$ROOT"
# Skip colcon when nothing a --symlink-install build depends on changed: the build files
# (package.xml, setup.py, setup.cfg, CMakeLists.txt, resource/), the interfaces (.msg, .srv,
# .action) by content, and the set of file names in every package (a new module, config or
# scenario needs its symlink). Source edits of existing files need no build.
build_stamp() {
  {
    printf '%s\n' "$MODE" "$PY" "${SKIP[*]:-}"
    find "$ROOT" -name package.xml -not -path "$ROOT/build/*" -not -path "$ROOT/install/*" \
      -not -path "$ROOT/.venv/*" -not -path "$ROOT/log/*" -printf '%h\n' | sort | while read -r pkg; do
      find "$pkg" \( -name __pycache__ -o -name '*.egg-info' -o -name .pytest_cache \) -prune -o -type f \
        -not -name '*.pyc' -printf '%P\n' | sort | sed "s#^#${pkg#"$ROOT"/}/#"
      find "$pkg" \( -name __pycache__ \) -prune -o -type f \( -name package.xml -o -name setup.py -o -name setup.cfg \
        -o -name CMakeLists.txt -o -name '*.msg' -o -name '*.srv' -o -name '*.action' -o -path '*/resource/*' \) \
        -print0 | sort -z | xargs -0 -r sha256sum
    done
  } | sha256sum | cut -d' ' -f1
}
stamp_file="$ROOT/build/.setup-build-stamp"
want_build="$(build_stamp)"
if [ "$FORCE" = 0 ] && [ -f "$ROOT/build/.symlink-install" ] && [ -f "$ROOT/install/setup.bash" ] \
   && [ "$(cat "$stamp_file" 2>/dev/null)" = "$want_build" ]; then
  say "workspace up to date (no build file, interface or package file list changed): colcon skipped"
  say "done: 'source scripts/env.sh' to use it"
  exit 0
fi
say "building the workspace with colcon ($MODE)"
# The workspace is built with --symlink-install: Python sources, configs and
# scenarios are used from the source tree, so an edit needs no rebuild (only a new
# file, entry point or interface does). A build/ made without it cannot be switched
# in place: start that one afresh.
if [ -d "$ROOT/build" ] && [ ! -f "$ROOT/build/.symlink-install" ]; then
  say "build/ was made without --symlink-install: rebuilding from scratch"
  rm -rf "$ROOT/build" "$ROOT/install"
fi
mkdir -p "$ROOT/build" && touch "$ROOT/build/.symlink-install"
log="$ROOT/log/setup-colcon.log"
mkdir -p "$ROOT/log"
if ! colcon --log-base "$ROOT/log" build \
      --symlink-install --base-paths "$ROOT" --build-base "$ROOT/build" --install-base "$ROOT/install" \
      ${SKIP[@]+"${SKIP[@]}"} \
      --event-handlers console_direct- console_cohesion- summary+ \
      --cmake-args -DPython3_EXECUTABLE="$PY" -DBUILD_TESTING=OFF >"$log" 2>&1; then
  tail -n 40 "$log" >&2
  die "colcon build failed (full log: $log)"
fi
tail -n 3 "$log"
echo "$want_build" > "$stamp_file"
say "done: 'source scripts/env.sh' to use it"
