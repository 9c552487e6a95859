# Source me: the environment every Causeway command runs in (the venv, the colcon install,
# headless rendering, offline hub, DDS on localhost). Works from any cwd.
#   source scripts/env.sh
_cw_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")/.." && pwd)"
export CAUSEWAY_ROOT="$_cw_root"
export VIRTUAL_ENV="$_cw_root/.venv"
case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;; esac
# The ROS wheels install their ament resources into the venv: it is an ament prefix too.
case ":${AMENT_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
if [ -f "$_cw_root/ros2_ws/install/local_setup.sh" ]; then
  # colcon's scripts reference unset variables; keep callers' `set -u` intact.
  _cw_u=$(set +o | grep nounset); set +u
  COLCON_CURRENT_PREFIX="$_cw_root/ros2_ws/install" . "$_cw_root/ros2_ws/install/local_setup.sh"
  eval "$_cw_u"; unset _cw_u
fi
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-egl}"
export HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1 HF_DATASETS_OFFLINE=1
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_HOME="${ROS_HOME:-$_cw_root/.ros_home}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
unset _cw_root
