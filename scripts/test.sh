#!/usr/bin/env bash
# Set everything up, then run the whole test suite (unit and rclpy integration). Extra
# arguments go to pytest.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
# the suite also covers the optional sweep backends (a local Ray on 127.0.0.1, Optuna)
export HAZARD_SWEEPS=1
"$PROJECT_ROOT/scripts/setup.sh"
hazard_overlay
cd "$PROJECT_ROOT"
export HAZARD_REQUIRE_ROS=1 HAZARD_REQUIRE_SWEEPS=1
exec "$VENV/bin/python" -m pytest "$@"
