# Sourced by every project script: the project's paths, the DDS safety defaults, and (once built)
# the ROS workspace overlay.
# DDS stays on this machine: Fast DDS must never multicast on the network.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unset ROS_LOCALHOST_ONLY  # deprecated in Jazzy; when set it overrides the discovery range
# A domain of our own unless the caller chose one (tests pick one per test process).
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 101 ))}"
PROJECT_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${HAZARD_VENV:-$PROJECT_ROOT/.venv}"
WS="$PROJECT_ROOT/ros2_ws"
export PROJECT_ROOT VENV WS

# The ROS wheels install an ament prefix into the venv itself.
hazard_overlay() {
  case ":${AMENT_PREFIX_PATH:-}:" in *":$VENV:"*) ;; *) export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
  case ":${CMAKE_PREFIX_PATH:-}:" in *":$VENV:"*) ;; *) export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac
  case ":$PATH:" in *":$VENV/bin:"*) ;; *) export PATH="$VENV/bin:$PATH" ;; esac
  if [ -f "$WS/install/local_setup.bash" ]; then
    # local_setup, not setup: setup.bash would chain through the venv prefix, which has none
    # shellcheck disable=SC1091
    set +u; source "$WS/install/local_setup.bash"; set -u 2>/dev/null || true
  fi
}
