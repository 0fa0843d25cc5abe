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


def test_pure_packages_type_check():
    """mypy over the engine, learners, planner and tools (everything but the rclpy nodes)."""
    pytest = __import__("pytest")
    if shutil.which("mypy") is None and not (Path(sys.executable).parent / "mypy").exists():
        pytest.skip("mypy not installed (requirements.txt installs it)")
    src = ROOT / "ros2_ws" / "src"
    files = sorted(str(p.relative_to(src)) for pkg in ("hazard_sim/hazard_sim", "segway_agent/segway_agent")
                   for p in (src / pkg).rglob("*.py") if "nodes" not in p.parts)
    res = subprocess.run([sys.executable, "-m", "mypy", "--ignore-missing-imports",
                          "--follow-imports=silent", "--no-error-summary",
                          "--cache-dir", str(ROOT / ".mypy_cache"), *files],
                         cwd=src, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
