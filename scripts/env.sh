# Sourced by every project script: the project's paths and the DDS safety defaults.
# DDS stays on this machine: Fast DDS must never multicast on the network.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unset ROS_LOCALHOST_ONLY  # deprecated in Jazzy; when set it overrides the discovery range
# A domain of our own unless the caller chose one (tests pick one per test process).
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 101 ))}"
PROJECT_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${HAZARD_VENV:-$PROJECT_ROOT/.venv}"
export PROJECT_ROOT VENV
