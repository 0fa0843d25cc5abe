#!/usr/bin/env bash
# Set everything up, then run the main job: one episode on the default scenario (a 32x32 sparse
# benchmark map, central ping A), printed as it ends, with a GIF of the run under out/.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
"$PROJECT_ROOT/scripts/setup.sh"
cd "$PROJECT_ROOT"
mkdir -p out
exec "$VENV/bin/python" -m hazard_sim replay --size 32 --density sparse --flood A --seed 1 \
  --gif out/demo.gif "$@"
