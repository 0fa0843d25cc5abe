import numpy as np
from PIL import Image

from hazard_sim import FloodConfig, HazardWorld
from hazard_sim.cli import main
from hazard_sim.generator import benchmark_map
from hazard_sim.grid import GridMap
from hazard_sim.replay import flee_west, random_policy, run_episode, save_episode


def test_episode_replay_writes_frames_and_gif(tmp_path):
    w = HazardWorld(benchmark_map(32, "sparse", 0).map, FloodConfig("B"))
    rng = np.random.default_rng(0)
    w.reset(rng)
    ep = run_episode(w, flee_west(rng), record=True, cell=4)
    assert ep.status.name in ("SUCCEEDED", "FAILED", "TIMED_OUT")
    assert len(ep.frames) == ep.ticks + 1 == len(ep.path)
    paths = save_episode(ep, gif=tmp_path / "run.gif", frames_dir=tmp_path / "frames")
    assert len(paths) == len(ep.frames) + 1
    gif = Image.open(tmp_path / "run.gif")
    assert gif.n_frames == len(ep.frames) and gif.size == (128, 128)


def test_flee_beats_random_on_calm_map():
    m = benchmark_map(32, "sparse", 0).map
    wins = {"flee": 0, "random": 0}
    for seed in range(10):
        for name, make in (("flee", flee_west), ("random", random_policy)):
            w = HazardWorld(m, FloodConfig("A", onset=10**5))
            rng = np.random.default_rng(seed)
            w.reset(rng)
            wins[name] += run_episode(w, make(rng)).success
    assert wins["flee"] >= 8 and wins["flee"] > wins["random"]


def test_cli_generate_show_replay_figure(tmp_path, capsys):
    out = tmp_path / "m.map"
    assert main(["generate", "--size", "16", "--density", "dense", "--seed", "2", "-o", str(out)]) == 0
    assert GridMap.load(out).shape == (16, 16)
    assert main(["show", "--map-file", str(out), "--flood-type", "C", "--tick", "5"]) == 0
    shown = capsys.readouterr().out
    assert "#" in shown and "R" in shown
    assert main(["replay", "--size", "32", "--flood-type", "D", "--gif", str(tmp_path / "r.gif"),
                 "--quiet"]) == 0
    assert (tmp_path / "r.gif").stat().st_size > 0
    assert main(["figure", "--size", "32", "-o", str(tmp_path / "f.png")]) == 0
    assert Image.open(tmp_path / "f.png").size[0] > 5 * 32


def test_cli_bad_map_file_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.map"
    bad.write_text("S..\nS?.\n")
    assert main(["show", "--map-file", str(bad)]) == 2
    assert "line 2, column 2: unknown symbol '?'" in capsys.readouterr().err
