"""Docstring conventions over this package, as `colcon test` runs them (ament_pep257).

The house convention, checked here: a docstring's summary starts on its first line (D212) and
may wrap onto the next; the closing quotes may end the last line of text. So the codes for the
other conventions (D205, D209, D213, D400, D401, D415) are off, as are ament's own defaults for
missing docstrings (D100-D107) and D203/D404.
"""

from pathlib import Path

import pytest
from ament_pep257.main import main

PKG = Path(__file__).resolve().parents[1]
IGNORE = ["D100", "D101", "D102", "D103", "D104", "D105", "D106", "D107", "D203", "D404",
          "D205", "D209", "D213", "D400", "D401", "D415"]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    assert main(argv=["--ignore", *IGNORE, "--", str(PKG)]) == 0, "docstring findings above"
