# source scripts/activate.sh: the project venv, ROS overlay and DDS-on-loopback settings in
# your shell, so `python -m ...`, the installed node executables and the tests work by hand.
# shellcheck disable=SC1091
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
hazard_overlay
# shellcheck disable=SC1091
source "$VENV/bin/activate"
