#!/usr/bin/env bash
# Set everything up, idempotently: a project venv (.venv) with the Python dependencies and the
# workspace's Python packages installed in editable mode. Re-running is a no-op unless
# requirements.txt or a package's setup.py changed. Needs only python3 (>= 3.10) with venv.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$PROJECT_ROOT"

PYTHON="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV with $($PYTHON --version 2>&1)"
  "$PYTHON" -m venv "$VENV" || {
    echo "setup: '$PYTHON -m venv' failed; on Debian/Ubuntu: sudo apt-get install python3-venv" >&2
    exit 1
  }
fi

pkgs=()
for d in ros2_ws/src/*/; do
  [ -f "$d/setup.py" ] && pkgs+=("$d")
done
stamp="$VENV/.hazard-setup"
want=$(cat requirements.txt "${pkgs[@]/%/setup.py}" | sha256sum | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
  echo "setup: installing Python dependencies into $VENV"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r requirements.txt
  editable=()
  for d in "${pkgs[@]}"; do editable+=(-e "$d"); done
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps "${editable[@]}"
  echo "$want" > "$stamp"
fi
echo "setup: ready ($VENV)"
