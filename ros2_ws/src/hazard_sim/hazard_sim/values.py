"""The one parser of setting values given as text: command-line options, launch arguments,
ROS parameter strings and params files, environment variables.

A leaf of the import graph (standard library only), so the declarations
(:mod:`hazard_sim.scenario`), the nodes and the launch file share it.

Booleans are the words ROS 2 itself reads as booleans in ``-p name:=value`` and params files
(rcl's YAML parser: ``true``/``yes``/``on``, ``false``/``no``/``off``, any case) plus ``1`` and
``0``; anything else is refused, never read as one or the other.
"""

from __future__ import annotations

import os
from typing import Any

TRUE_WORDS = ("1", "true", "yes", "on")
FALSE_WORDS = ("0", "false", "no", "off")


def parse_bool(text: str, what: str = "value") -> bool:
    """``text`` as a boolean (:data:`TRUE_WORDS`, :data:`FALSE_WORDS`, any case, spaces
    around ignored), or ``ValueError``: ``<what> must be true or false, got 'x'``."""
    word = str(text).strip().lower()
    if word in TRUE_WORDS:
        return True
    if word in FALSE_WORDS:
        return False
    raise ValueError(f"{what} must be true or false ({'/'.join(TRUE_WORDS)} or "
                     f"{'/'.join(FALSE_WORDS)}), got {text!r}")


def parse(kind: type, text: str, what: str = "value", unit: str = "") -> Any:
    """``text`` as a value of ``kind`` (``bool``, ``int``, ``float`` or ``str``); a text that
    is not one is ``ValueError`` naming ``what`` (and the unit). Ranges are the declaration's
    business (:meth:`hazard_sim.scenario.Setting.check`)."""
    if kind is bool:
        return parse_bool(text, what)
    if kind is str:
        return text
    try:
        return int(text, 10) if kind is int else float(text)
    except (TypeError, ValueError):
        want = "an integer" if kind is int else "a number"
        unit = f" [{unit}]" if unit else ""
        raise ValueError(f"{what} must be {want}{unit}, got {text!r}") from None


def env_flag(name: str, default: bool) -> bool:
    """The boolean environment variable ``name`` (unset or empty: ``default``); a word that is
    not a boolean is ``ValueError`` naming the variable."""
    text = os.environ.get(name, "")
    return default if not text.strip() else parse_bool(text, name)
