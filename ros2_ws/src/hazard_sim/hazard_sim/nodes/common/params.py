"""Parameters from :class:`~hazard_sim.scenario.Setting` declarations, the same way for every
node: one descriptor builder, one declaration call, one check.

* :func:`descriptor`: description (with unit, range, choices and the meaning of 0), integer or
  floating-point range, ``read_only``.
* :func:`declare`: declares a node's settings; an integer given for a float setting
  (``-p tick_rate:=5``, ``ros2 param set /world tick_rate 5``) is accepted as that float.
* :func:`check`: the on-set check (choices, ranges, extra checks) naming the value.

One validation path: start-up overrides (``-p``, ``--params-file``, launch), ``ros2 param set``
and the world's ``reset`` service all pass :func:`normalize` (an int for a float, a choice in
another case: ``e`` -> ``E``) and then :func:`check`, which runs before rclpy's own range check,
so a refusal always names the value, the unit and the range. An override of a parameter the
node does not declare (a typo in a params file) stops the node naming it, with the closest name.
"""

from __future__ import annotations

from typing import Callable, Iterable, Mapping

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from ... import values
from ...scenario import Setting
from .declarations import with_close_names


def descriptor(s: Setting, read_only: bool = False) -> ParameterDescriptor:
    d = ParameterDescriptor(description=s.describe(), read_only=read_only)
    if s.kind is int and s.low is not None:
        d.integer_range = [IntegerRange(from_value=int(s.low), to_value=int(s.high), step=1)]
    elif s.kind is float and s.low is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(s.low),
                                                     to_value=float(s.high), step=0.0)]
    if s.choices:
        d.additional_constraints = "one of: " + ", ".join(s.choices)
    return d


#: parameters every node has besides its settings (rclpy's own), and override prefixes
ROS_OWN = ("use_sim_time", "start_type_description_service")
ROS_PREFIXES = ("qos_overrides.",)


def normalize_one(s: Setting | None, p: Parameter) -> Parameter:
    """An int for a float setting as that float; a string choice given in another case as the
    choice (``e`` -> ``E``, ``Dense`` -> ``dense``); for a boolean setting a string or an int
    the one value parser reads as a boolean (``'yes'``, ``1``: :func:`hazard_sim.values.parse_bool`,
    the words of the command line and the launch file). Anything else unchanged (check
    refuses it)."""
    if s is None:
        return p
    if s.kind is float and p.type_ == Parameter.Type.INTEGER:
        return Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
    if s.kind is bool and p.type_ in (Parameter.Type.STRING, Parameter.Type.INTEGER):
        try:
            return Parameter(p.name, Parameter.Type.BOOL, values.parse_bool(str(p.value)))
        except ValueError:
            return p
    if s.choices and p.type_ == Parameter.Type.STRING and p.value not in s.choices:
        same = [c for c in s.choices if c.lower() == p.value.strip().lower()]
        if len(same) == 1:
            return Parameter(p.name, Parameter.Type.STRING, same[0])
    return p


def normalize(settings: Mapping[str, Setting], params: list[Parameter]) -> list[Parameter]:
    return [normalize_one(settings.get(p.name), p) for p in params]


def unknown_overrides(names: Iterable[str], settings: Iterable[str]) -> str | None:
    """The error text for overrides nobody declares (with the closest names), or None."""
    known = list(settings) + list(ROS_OWN)
    unknown = sorted(n for n in set(names) - set(known) if not n.startswith(ROS_PREFIXES))
    if not unknown:
        return None
    return (f"unknown parameter(s) {with_close_names(unknown, known)} (from -p or a params "
            "file); see --help for this node's parameters")


def in_code(kwargs: dict) -> list:
    """The ``parameter_overrides`` a node was constructed with (call before ``super().__init__``
    and keep the result as ``self._in_code_overrides``)."""
    return list(kwargs.get("parameter_overrides") or [])


def declare(node: Node, settings: Iterable[Setting], read_only: Iterable[str] = ()) -> dict[str, Setting]:
    """Declare ``settings`` on ``node`` (overrides from ``--ros-args`` / launch apply) and
    return them by name. Register :func:`check` first so a bad override is refused."""
    by_name = {s.name: s for s in settings}
    read_only = set(read_only)
    overrides = node._parameter_overrides  # rclpy keeps --ros-args / launch values here
    # typed by a user (-p, --params-file, launch): checked; given in code (parameter_overrides=
    # of an in-process graph) are the caller's business
    in_code = {p.name for p in getattr(node, "_in_code_overrides", ())}
    why = unknown_overrides(set(overrides) - in_code, by_name)
    if why:
        raise ValueError(why)
    # an int override of a float setting (rclpy would refuse it as the wrong type), a choice in
    # another case: the same normalization as ros2 param set and the reset service
    for name, p in list(overrides.items()):
        overrides[name] = normalize_one(by_name.get(name), p)
    node.add_pre_set_parameters_callback(lambda params: normalize(by_name, params))
    _check_first(node, by_name)
    node.declare_parameters("", [(s.name, s.default, descriptor(s, s.name in read_only))
                                 for s in by_name.values()])
    return by_name


def _check_first(node: Node, settings: Mapping[str, Setting]) -> None:
    """Run :func:`check` before rclpy's descriptor check (its range error has no unit), at
    declaration and at every set."""
    apply = node._apply_descriptors

    def checked(parameter_list, descriptors, check_read_only=True):
        res = check(settings, [p for p in parameter_list if p.type_ != Parameter.Type.NOT_SET])
        return res if not res.successful else apply(parameter_list, descriptors, check_read_only)
    node._apply_descriptors = checked


def check(settings: Mapping[str, Setting], params: list[Parameter],
          extra: Mapping[str, Callable[[object], str | None]] | None = None) -> SetParametersResult:
    """The on-set check: each value against its declaration (and ``extra[name](value)``, which
    returns an error text or None). The first bad value refuses the whole set."""
    for p in params:
        s = settings.get(p.name)
        if s is None:
            continue
        try:
            s.check(p.value)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if extra and p.name in extra:
            why = extra[p.name](p.value)
            if why:
                return SetParametersResult(successful=False, reason=why)
    return SetParametersResult(successful=True)


def help_text(settings: Iterable[Setting]) -> str:
    """The parameter table for a node's ``--help``."""
    rows = []
    for s in settings:
        default = s.default if not isinstance(s.default, str) else repr(s.default)
        rows.append(f"  {s.name:<15} {str(default):<10} {s.describe()}")
    return "\n".join(rows)
