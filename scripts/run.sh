#!/usr/bin/env bash
# Run a command in the workspace environment: .venv activated and the ROS 2
# workspace sourced (ros2_ws/install/local_setup.bash; with EXO_USE_SYSTEM_ROS=1
# the system ROS first). Examples:
#   scripts/run.sh pytest tests/ros/test_pubsub.py -k isolated
#   scripts/run.sh python -c 'from exo_msgs.msg import LiftTask'
#   scripts/run.sh exo-predict --help
# Does not set up anything: run `make setup` first.
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
if ! [ -f "$VENV/bin/activate" ] || ! [ -f "$ROOT/ros2_ws/install/local_setup.bash" ]; then
    echo "run: error: the workspace is not set up (no .venv or ros2_ws/install): run 'make setup'" >&2
    exit 1
fi
if [ "${EXO_USE_SYSTEM_ROS:-0}" = 1 ]; then
    # shellcheck disable=SC1090,SC1091
    source "${EXO_SYSTEM_ROS_DIR:-/opt/ros/jazzy}/setup.bash"
else
    # The ROS wheels' ament index (type supports, RMW) lives under the venv prefix.
    case ":${AMENT_PREFIX_PATH:-}:" in *":$VENV:"*) ;; *) export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
    case ":${CMAKE_PREFIX_PATH:-}:" in *":$VENV:"*) ;; *) export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac
fi
# shellcheck disable=SC1091
source "$VENV/bin/activate"
# shellcheck disable=SC1091
source "$ROOT/ros2_ws/install/local_setup.bash"
[ $# -gt 0 ] || { echo "usage: scripts/run.sh COMMAND [ARGS...]" >&2; exit 2; }
exec "$@"
