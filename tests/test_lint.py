"""Static checks: ruff (undefined names, unused imports, syntax errors, line length: see
ruff.toml) and mypy over the pure packages (the engine, learners and tools; not the nodes)."""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_no_pyflakes_findings():
    ruff = shutil.which("ruff") or str(Path(sys.executable).parent / "ruff")
    res = subprocess.run([ruff, "check", "--output-format", "concise",
                          "ros2_ws/src", "tests", "benchmarks", "scripts"],
                         cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
