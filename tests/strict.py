"""JSON parsed as RFC 8259 has it: ``NaN``, ``Infinity`` and ``-Infinity`` are not JSON (a
strict parser refuses the whole document), so every JSON mmtrack writes is read back here."""

from __future__ import annotations

import json
from typing import Any


def _refuse(constant: str) -> Any:
    raise ValueError(f"{constant} is not JSON (RFC 8259): write null for a missing number")


def strict_json(text: str | bytes) -> Any:
    """``json.loads`` refusing the non-standard constants."""
    return json.loads(text, parse_constant=_refuse)
