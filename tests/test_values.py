"""One value parser (hazard_sim.values) for every front end: the command line, launch
arguments, ROS parameter strings (and so params files) and environment variables read the
same words as the same values, and refuse the same ones."""

import argparse

import pytest

from hazard_sim import scenario, values

TRUE = ["1", "true", "True", "YES", "on", " on "]
FALSE = ["0", "false", "False", "no", "OFF"]
BAD = ["", "2", "maybe", "nope", "truee"]


def _cli(text):
    try:
        return scenario.arg_type("station")(text)
    except argparse.ArgumentTypeError as exc:
        raise ValueError(str(exc)) from None


def _launch(text):
    from segway_agent.nodes.declarations import launch_value
    return launch_value("lockstep", text)


def _launch_own(text):
    from segway_agent.nodes.declarations import parse_bool
    return parse_bool("use_rviz", text)


def _env(text, monkeypatch):
    from segway_agent import kernel, planner
    monkeypatch.setenv("HAZARD_KERNEL", text)
    off = kernel.disabled_by_env()
    if planner.numba is not None:
        assert planner.compiled() is (not off)
    return not off


def _ros(text):
    from rclpy.parameter import Parameter

    from hazard_sim.nodes.common.declarations import WORLD
    from hazard_sim.nodes.common.params import normalize_one
    s = {x.name: x for x in WORLD}["lockstep"]
    p = normalize_one(s, Parameter("lockstep", Parameter.Type.STRING, text))
    if p.type_ != Parameter.Type.BOOL:
        raise ValueError(f"not a boolean: {text!r}")
    return p.value


FRONT_ENDS = ["cli", "launch", "launch_own", "env", "ros"]


def _read(front, text, monkeypatch):
    if front == "env":
        return _env(text, monkeypatch)
    return {"cli": _cli, "launch": _launch, "launch_own": _launch_own, "ros": _ros}[front](text)


@pytest.mark.parametrize("front", FRONT_ENDS)
def test_every_front_end_reads_the_same_boolean_words(front, monkeypatch):
    for text in TRUE:
        assert _read(front, text, monkeypatch) is True, (front, text)
    for text in FALSE:
        assert _read(front, text, monkeypatch) is False, (front, text)
    for text in BAD:
        if front == "env" and not text.strip():
            assert _read(front, text, monkeypatch) is True  # unset/empty: the default
            continue
        with pytest.raises(ValueError, match="must be true or false|not a boolean"):
            _read(front, text, monkeypatch)


def test_an_int_ros_parameter_for_a_boolean_is_that_boolean():
    from rclpy.parameter import Parameter

    from hazard_sim.nodes.common.declarations import WORLD
    from hazard_sim.nodes.common.params import normalize_one
    s = {x.name: x for x in WORLD}["loop"]
    assert normalize_one(s, Parameter("loop", Parameter.Type.INTEGER, 0)).value is False
    assert normalize_one(s, Parameter("loop", Parameter.Type.INTEGER, 7)).type_ == \
        Parameter.Type.INTEGER  # refused later by the check, naming the value


def test_numbers_parse_alike_on_the_command_line_and_in_launch():
    from segway_agent.nodes.declarations import launch_value
    assert scenario.arg_type("flood_speed")("0.5") == launch_value("flood_speed", "0.5") == 0.5
    with pytest.raises(argparse.ArgumentTypeError, match="must be a number"):
        scenario.arg_type("flood_speed")("fast")
    with pytest.raises(ValueError, match="flood_speed must be a number"):
        launch_value("flood_speed", "fast")
    assert values.parse(int, "12") == 12
    with pytest.raises(ValueError, match="size must be an integer"):
        values.parse(int, "1.5", "size")


def test_one_parser_family_in_the_source():
    """No module keeps its own list of boolean words."""
    import pathlib
    root = pathlib.Path(__file__).resolve().parents[1] / "ros2_ws" / "src"
    for path in root.rglob("*.py"):
        if path.name == "values.py" or "/test/" in str(path):
            continue
        text = path.read_text()
        for words in ('"no", "off"', '"false", "1"', '"true", "1"', '"yes", "on"'):
            assert words not in text, f"{path}: its own boolean words ({words})"
