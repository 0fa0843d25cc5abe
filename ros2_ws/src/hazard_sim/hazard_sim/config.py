"""Helpers for the frozen configuration dataclasses (floods, sensors, rewards, learners, runs)."""

from __future__ import annotations

from dataclasses import fields
from typing import Mapping


def check_known(cls, data: Mapping, what: str) -> None:
    """Raise ``ValueError`` naming every key of ``data`` that is not a field of ``cls``."""
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"unknown {what}(s) {unknown}; known: {sorted(known)}")
