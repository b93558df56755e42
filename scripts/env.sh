# Source this file from bash to use the project venv:  source scripts/env.sh
#
# Puts .venv/bin first on PATH and sets VIRTUAL_ENV. Sets AMENT_PREFIX_PATH to include
# the venv, which the ROS 2 wheels do not do themselves: without it ament_index lookups
# (package share directories, message definitions) fail. ROS discovery is kept on this
# machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) unless you have chosen otherwise.
# Safe under `set -u`; sourcing it twice changes nothing.

_tether_sim_repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export VIRTUAL_ENV="$_tether_sim_repo/.venv"
case ":${PATH:-}:" in
  ":$VIRTUAL_ENV/bin:"*) ;;
  *) export PATH="$VIRTUAL_ENV/bin${PATH:+:$PATH}" ;;
esac
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$VIRTUAL_ENV:"*) ;;
  *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
unset _tether_sim_repo
