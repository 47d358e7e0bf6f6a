"""Reading a URDF into a pinocchio model, urdfdom's messages turned into ours."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import pinocchio as pin

from mmtrack.errors import InputError


def parse_urdf(urdf: Path, text: str | None = None) -> pin.Model:
    """The arm model of the URDF file ``urdf`` (or of its ``text``, ``urdf`` then naming it
    in messages); urdfdom's own stderr lines go into our message instead."""
    with tempfile.TemporaryFile() as captured:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(captured.fileno(), 2)
        try:
            arm = pin.buildModelFromUrdf(str(urdf)) if text is None else pin.buildModelFromXML(text)
            failure = None
        except (RuntimeError, ValueError, OSError) as exc:
            failure = exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        parser_lines = captured.read().decode("utf-8", "replace").splitlines()
    if failure is not None:
        said = [ln.split("Error:", 1)[1].strip() for ln in parser_lines if "Error:" in ln]
        reason = said[0] if said else "not a valid URDF model"
        raise InputError(f"{urdf}: cannot build a model from this URDF ({reason})") from failure
    return arm
