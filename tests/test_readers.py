"""The three bounded readers (map files, Q-tables, JSON records) fail the same way: one helper,
:func:`hazard_sim.fileio.read_bounded`, one wording per failure, each naming the file."""

import pytest

from hazard_sim.grid import MapFormatError, read_bounded
from hazard_sim.schemas import SchemaError, read_json
from segway_agent.qtable import QTableError, load_learner

READERS = {
    "map file": (read_bounded, MapFormatError),
    "Q-table file": (load_learner, QTableError),
    "settings file": (lambda p: read_json(p, "settings file"), SchemaError),
}


@pytest.mark.parametrize("what", READERS)
def test_missing_folder_and_unreadable_read_alike(tmp_path, monkeypatch, what):
    read, error = READERS[what]
    missing = tmp_path / "missing"
    with pytest.raises(error, match=f"^{missing}: no such {what}$"):
        read(missing)
    with pytest.raises(error, match=f"^{tmp_path}: is a folder, not a {what}$"):
        read(tmp_path)
    locked = tmp_path / "locked"
    locked.write_bytes(b"x")

    def denied(path, *a, **k):  # chmod 0 does not stop root, so the OS error is simulated
        raise PermissionError(13, "Permission denied", str(path))
    import hazard_sim.fileio
    monkeypatch.setattr(hazard_sim.fileio, "open", denied, raising=False)
    with pytest.raises(error, match=rf"^{locked}: permission denied \(cannot read the {what}\)$"):
        read(locked)


def test_one_helper_reads_them_all():
    """No reader keeps its own copy of the except-ladder."""
    import inspect

    import hazard_sim.grid
    import hazard_sim.schemas
    import segway_agent.qtable
    for mod in (hazard_sim.grid, hazard_sim.schemas, segway_agent.qtable):
        assert "except IsADirectoryError" not in inspect.getsource(mod), mod.__name__
