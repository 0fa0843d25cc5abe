"""Parameters from :class:`~hazard_sim.scenario.Setting` declarations, the same way for every
node: one descriptor builder, one declaration call, one check.

* :func:`descriptor`: description (with unit, range, choices and the meaning of 0), integer or
  floating-point range, ``read_only``.
* :func:`declare`: declares a node's settings; an integer given for a float setting
  (``-p tick_rate:=5``, ``ros2 param set /world tick_rate 5``) is accepted as that float.
* :func:`check`: the on-set check (choices, ranges, extra checks) naming the value.
"""

from __future__ import annotations

from typing import Callable, Iterable, Mapping

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from ...scenario import Setting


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


def _as_float(settings: Mapping[str, Setting], params: list[Parameter]) -> list[Parameter]:
    out = []
    for p in params:
        s = settings.get(p.name)
        if s is not None and s.kind is float and p.type_ == Parameter.Type.INTEGER:
            p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
        out.append(p)
    return out


def declare(node: Node, settings: Iterable[Setting], read_only: Iterable[str] = ()) -> dict[str, Setting]:
    """Declare ``settings`` on ``node`` (overrides from ``--ros-args`` / launch apply) and
    return them by name. Register :func:`check` first so a bad override is refused."""
    by_name = {s.name: s for s in settings}
    read_only = set(read_only)
    # an int override of a float setting: rclpy would refuse it as the wrong type
    overrides = node._parameter_overrides  # rclpy keeps --ros-args / launch values here
    for name, p in list(overrides.items()):
        s = by_name.get(name)
        if s is not None and s.kind is float and p.type_ == Parameter.Type.INTEGER:
            overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(p.value))
    node.add_pre_set_parameters_callback(lambda params: _as_float(by_name, params))
    node.declare_parameters("", [(s.name, s.default, descriptor(s, s.name in read_only))
                                 for s in by_name.values()])
    return by_name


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
