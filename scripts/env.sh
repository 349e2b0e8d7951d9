# Source this file (bash) to get the project's environment:
#   source scripts/env.sh
# It activates .venv (the pip-wheel ROS 2) unless a real ROS 2 Jazzy is already
# sourced, sources install/setup.bash, and puts the `ros2 run` shim on PATH only
# when no real `ros2` command exists. Run scripts/setup.sh first.
_uav_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if ! { [ "${ROS_DISTRO:-}" = "jazzy" ] && command -v ros2 >/dev/null 2>&1; }; then
  if [ -f "$_uav_root/.venv/bin/activate" ]; then
    # shellcheck disable=SC1091
    . "$_uav_root/.venv/bin/activate"
    case ":${AMENT_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *)
      export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}";; esac
    case ":${LD_LIBRARY_PATH:-}:" in *":$VIRTUAL_ENV/lib:"*) ;; *)
      export LD_LIBRARY_PATH="$VIRTUAL_ENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}";; esac
  else
    echo "[env] no .venv and no sourced ROS 2 Jazzy: run scripts/setup.sh first" >&2
  fi
fi
if [ -f "$_uav_root/install/setup.bash" ]; then
  # colcon's setup.bash is not `set -u` safe.
  case "$-" in *u*) _uav_had_u=1; set +u;; *) _uav_had_u=0;; esac
  # shellcheck disable=SC1091
  . "$_uav_root/install/setup.bash"
  [ "$_uav_had_u" = 1 ] && set -u
  unset _uav_had_u
else
  echo "[env] $_uav_root/install/setup.bash missing: run scripts/setup.sh" >&2
fi
if ! command -v ros2 >/dev/null 2>&1; then
  export PATH="$_uav_root/scripts/ros2_shim:$PATH"
fi
# DDS on the loopback interface only (docs/security.md): the workspace's Fast DDS profile, unless
# a profile is already chosen (FASTRTPS_DEFAULT_PROFILES_FILE) or UAV_FASTDDS_PROFILE names another
# one ("none": Fast DDS defaults, every interface). Jazzy's Fast DDS 2.14 reads FASTRTPS_*; Fast DDS 3
# reads FASTDDS_*. With this profile the discovery range must stay SYSTEM_DEFAULT: rmw_fastrtps'
# LOCALHOST range adds its own UDP sockets on every interface (measured with ss); the profile itself
# confines discovery to 127.0.0.1.
if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ] && [ "${UAV_FASTDDS_PROFILE:-}" != "none" ]; then
  export FASTRTPS_DEFAULT_PROFILES_FILE="${UAV_FASTDDS_PROFILE:-$_uav_root/uav_team_msgs/config/fastdds_loopback.xml}"
  export FASTDDS_DEFAULT_PROFILES_FILE="$FASTRTPS_DEFAULT_PROFILES_FILE"
fi
case "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" in *fastdds_loopback.xml)
  export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT; unset ROS_LOCALHOST_ONLY;; esac
export UAV_TEAM_ROOT="$_uav_root"
unset _uav_root
