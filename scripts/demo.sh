#!/usr/bin/env bash
# Set everything up, then run the main job: the ROS 2 graph (world, observation station, agent)
# on the default scenario (32x32 sparse benchmark map 0, central ping A). The sensors fail at
# tick 12; the run is shown as it goes and ends with the outcome and a GIF under out/.
# Extra arguments go to the demo (see: scripts/demo.sh --help).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
"$PROJECT_ROOT/scripts/setup.sh"
hazard_overlay
cd "$PROJECT_ROOT"
exec "$VENV/bin/python" -m segway_agent.cli.demo --gif out/demo.gif "$@"
