"""premise: each learner trains with the settings searched for it (or both with Double-Q's,
the first comparison), and its table's significance test is the textbook one."""

import csv
import math

import pytest

from segway_agent.cli.premise import TUNINGS, _groups, main as premise, table, two_proportion_p
from segway_agent.settings import DEFAULT_SETTINGS, Q_SETTINGS, load_settings


def test_two_proportion_p_is_the_pooled_z_test():
    # 90/100 against 80/100: pooled 0.85, se = sqrt(.85 * .15 * .02), z = 0.1 / se
    z = 0.1 / math.sqrt(0.85 * 0.15 * 0.02)
    assert abs(two_proportion_p(90, 100, 80, 100) - math.erfc(z / math.sqrt(2))) < 1e-12
    assert abs(two_proportion_p(80, 100, 90, 100) - two_proportion_p(90, 100, 80, 100)) < 1e-12
    assert two_proportion_p(100, 100, 100, 100) == 1.0
    assert two_proportion_p(50, 100, 50, 100) == 1.0


def test_own_tuning_reads_q_learnings_own_groups_for_every_report_cell():
    from segway_agent.cli.premise import REPORT_CELLS
    assert TUNINGS["own"] == {"double_q": DEFAULT_SETTINGS, "q": Q_SETTINGS}
    assert set(TUNINGS["double_q"].values()) == {DEFAULT_SETTINGS}
    g = _groups("own", list(REPORT_CELLS), ["double_q", "q"])
    assert g["q"] == load_settings(Q_SETTINGS) and g["double_q"] == load_settings(DEFAULT_SETTINGS)
    assert g["q"][(128, "sparse")] != g["double_q"][(128, "sparse")]  # a search of its own
    with pytest.raises(ValueError, match="no 32 dense group for q"):
        _groups("own", ["32:dense:A"], ["q"])
    _groups("double_q", ["32:dense:A"], ["q"])  # the Double-Q file has every group


def test_premise_writes_rows_and_tabulates_them(tmp_path, capsys):
    out = tmp_path / "p.csv"
    assert premise(["--cells", "32:sparse:A", "--seeds", "0", "--iterations", "2", "--pairs", "1",
                    "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert [r["learner"] for r in rows] == ["double_q", "q"]
    assert all(int(r["episodes"]) == 10 for r in rows)
    capsys.readouterr()
    assert premise(["--table", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("| cell |") and "| 32 sparse A |" in text
    assert premise(["--cells", "32:dense:A", "--out", str(tmp_path / "x.csv")]) == 2
    assert "no 32 dense group" in capsys.readouterr().err


def test_table_means_seeds_and_pools_episodes():
    def row(learner, seed, value, ret, success):
        return {"size": "32", "density": "sparse", "flood": "A", "learner": learner,
                "seed": str(seed), "value": str(value), "return": str(ret),
                "bias": str(value - ret), "greedy_success": str(success), "episodes": "200"}
    rows = [row("double_q", 0, 0.4, 1.0, 0.9), row("double_q", 1, 0.6, 1.0, 1.0),
            row("q", 0, 0.8, 1.0, 0.8), row("q", 1, 0.8, 1.2, 0.9)]
    p = two_proportion_p(380, 400, 340, 400)
    assert table(rows).splitlines()[2] == (
        f"| 32 sparse A | 0.50 | 1.00 | -0.50 | 0.80 | 1.10 | -0.30 "
        f"| 95.0 (90.0-100.0) / 85.0 (80.0-90.0) | {p:.2g} |")
