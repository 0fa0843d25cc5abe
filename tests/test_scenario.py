"""The scenario's one declaration per setting, and what is derived from it."""

import argparse

import pytest

from hazard_sim import build, scenario
from hazard_sim.floods import FloodConfig
from hazard_sim.scenario import SETTINGS, Scenario
from hazard_sim.sensors import SensorConfig
from hazard_sim.world import Rewards


def test_every_setting_is_declared_with_help_and_a_valid_default():
    assert set(SETTINGS) == set(Scenario.__dataclass_fields__)
    for s in SETTINGS.values():
        assert s.help and s.group in scenario.GROUPS
        assert s.check(s.default) == s.default
        if s.kind in (int, float):
            assert s.low is not None and s.high is not None and s.low <= s.default <= s.high


def test_engine_configs_take_their_defaults_from_the_declaration():
    sc = Scenario()
    assert build.sensor_config(sc) == SensorConfig()
    fc = build.flood_config(sc)
    assert fc == FloodConfig()  # flood_speed 0 = the type's default
    assert build.reward_config(sc) == Rewards()  # HazardWorld(), the Gym env and train: one reward
    from hazard_sim.env import HazardRelocationEnv
    assert HazardRelocationEnv(size=32).rewards == build.reward_config(sc)


def test_zero_means_default_and_a_speed_reaches_the_flood():
    assert build.flood_config(Scenario(flood_type="D")).speed == 0.5
    assert build.flood_config(Scenario(flood_type="D", flood_speed=1.25)).speed == 1.25
    assert Scenario(max_steps=0).steps_limit is None


@pytest.mark.parametrize("name, value, match", [
    ("flood_speed", -1.0, r"flood_speed must be in \[0, 100\] \[cells/tick\], got -1.0"),
    ("flood_type", "Q", "flood_type must be one of A, B, C, D, E, got 'Q'"),
    ("window", 2.5, r"window must be an integer \[cells\], got 2.5"),
    ("window", True, "window must be an integer"),
    ("size", 4, r"size must be in \[8, 1024\] \[cells\]"),
])
def test_bad_values_name_setting_range_and_unit(name, value, match):
    with pytest.raises(ValueError, match=match):
        Scenario(**{name: value})


def test_the_engine_configs_refuse_what_the_declaration_refuses():
    with pytest.raises(ValueError, match="sensor forecast"):
        SensorConfig(forecast=-1)
    with pytest.raises(ValueError, match="flood edge"):
        FloodConfig("D", edge="up")


def test_command_line_options_are_the_fields():
    ap = argparse.ArgumentParser()
    scenario.add_arguments(ap)
    args = ap.parse_args(["--flood-type", "D", "--flood-speed", "1.5", "--window", "6",
                          "--reward-failure", "-1"])
    sc = scenario.from_args(args)
    assert (sc.flood_type, sc.flood_speed, sc.window, sc.reward_failure) == ("D", 1.5, 6, -1.0)
    assert scenario.from_args(ap.parse_args([])) == Scenario()
    with pytest.raises(SystemExit):
        ap.parse_args(["--flood-type", "Q"])


def test_round_trip_through_plain_data():
    sc = Scenario(flood_type="E", ping_rate=0.1)
    assert Scenario.from_dict(sc.to_dict()) == sc
    with pytest.raises(ValueError, match=r"unknown scenario setting\(s\) \['speed'\]"):
        Scenario.from_dict({"speed": 1.0})


def test_params_yaml_is_valid_yaml_with_every_value():
    yaml = pytest.importorskip("yaml")
    text = scenario.params_yaml({"world": [(s.name, s.default, s.describe())
                                           for s in scenario.ros_parameters()]})
    data = yaml.safe_load(text)
    assert data["/**/world"]["ros__parameters"] == {s.name: s.default for s in SETTINGS.values()}


def _imports_among(package_dir):
    """``{module: {modules of the package it imports}}`` for every module under
    ``package_dir``, counting imports anywhere in a file (inside functions too)."""
    import ast
    from pathlib import Path

    root = Path(package_dir)
    top = root.name

    def name_of(path: Path) -> str:
        parts = [top, *path.relative_to(root).with_suffix("").parts]
        return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)

    modules = {name_of(p): p for p in root.rglob("*.py")}
    graph: dict[str, set] = {}
    for mod, path in modules.items():
        pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
        deps: set = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = pkg.split(".")
                    anchor = anchor[:len(anchor) - (node.level - 1)]
                    base = ".".join(anchor + ([base] if base else []))
                for a in node.names:  # "from . import x": the submodule x when there is one
                    deps.add(f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base)
        graph[mod] = {d for d in deps if d in modules and d != mod}
    return graph


def _cycle(graph):
    """One import cycle as a list of modules, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state:
                found = visit(d)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_engine_has_no_import_cycle():
    """scenario is the leaf declaration; building engine objects from it lives above the engine
    (hazard_sim.build). Imports inside functions count: a deferred import is still a circle."""
    from pathlib import Path

    import hazard_sim
    graph = _imports_among(Path(hazard_sim.__file__).parent)
    # the declarations import only the value parser, itself a leaf
    assert graph["hazard_sim.scenario"] <= {"hazard_sim.values"}, graph["hazard_sim.scenario"]
    assert graph["hazard_sim.values"] == set(), graph["hazard_sim.values"]
    assert "hazard_sim.build" in graph["hazard_sim.nodes.world"]  # the analysis sees imports
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None
