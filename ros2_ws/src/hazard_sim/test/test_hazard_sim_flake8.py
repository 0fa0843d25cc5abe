"""flake8 over this package, as `colcon test` runs it (ament_flake8 with the workspace's
ros2_ws/ament_flake8.ini: the same limits as the project's ruff.toml)."""

from pathlib import Path

import pytest
from ament_flake8.main import main_with_errors

PKG = Path(__file__).resolve().parents[1]
CONFIG = PKG.parents[1] / "ament_flake8.ini"


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors = main_with_errors(argv=["--config", str(CONFIG), str(PKG)])
    assert rc == 0, f"{len(errors)} flake8 finding(s):\n" + "\n".join(errors)
