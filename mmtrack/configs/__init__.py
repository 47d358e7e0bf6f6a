"""The configs shipped with mmtrack: robots, controllers, scenarios, job defaults, schemas."""

from __future__ import annotations

from importlib import resources


def shipped(kind: str) -> list[str]:
    """Names of the shipped configs of ``kind`` (``controllers``, ``scenarios``, ``robots``)."""
    folder = resources.files("mmtrack.configs") / kind
    return sorted(
        p.name.removesuffix(".yaml") for p in folder.iterdir() if p.name.endswith(".yaml")
    )
