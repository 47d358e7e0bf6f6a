"""Reading a URDF into a pinocchio model (urdfdom's messages turned into ours), and the
whole-body model of the mobile manipulator built on it."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from mmtrack.errors import InputError
from mmtrack.io.text import decode_text, read_bytes

if TYPE_CHECKING:
    from mmtrack.model.robot import BaseParams


def parse_urdf(urdf: Path, text: str | None = None) -> pin.Model:
    """The arm model of the URDF file ``urdf`` (or of its ``text``, ``urdf`` then naming it
    in messages); urdfdom's own stderr lines go into our message instead. The file is read
    here, bounded (:func:`mmtrack.io.text.read_bytes`), never by urdfdom."""
    if text is None:
        text = decode_text(read_bytes(urdf, "URDF"), str(urdf))
    with tempfile.TemporaryFile() as captured:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(captured.fileno(), 2)
        try:
            arm = pin.buildModelFromXML(text)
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


def whole_body_model(base: BaseParams, urdf: Path, text: str | None = None) -> pin.Model:
    """The mobile manipulator: a planar base joint (a box of ``base``'s mass and size) with
    the arm of ``urdf`` (or its ``text``) on the mount pose."""
    arm = parse_urdf(urdf, text)
    if arm.nq != arm.nv:
        raise InputError(
            f"{urdf}: only revolute/prismatic arm joints are supported "
            "(continuous joints have 2 coordinates); give them limits"
        )
    b = base
    model = pin.Model()
    base_joint = model.addJoint(0, pin.JointModelPlanar(), pin.SE3.Identity(), "base_joint")
    lx, ly, lz = b.size
    inertia = pin.Inertia(
        b.mass,
        np.array(b.com),
        np.diag(
            [
                b.mass * (ly**2 + lz**2) / 12,
                b.mass * (lx**2 + lz**2) / 12,
                b.mass * (lx**2 + ly**2) / 12,
            ]
        ),
    )
    model.appendBodyToJoint(base_joint, inertia, pin.SE3.Identity())
    body = model.addBodyFrame("base_footprint", base_joint, pin.SE3.Identity(), 0)
    rotation = pin.rpy.rpyToMatrix(*b.mount.rpy)
    mount = pin.SE3(rotation, np.array(b.mount.xyz))
    mount_frame = model.addFrame(
        pin.Frame("arm_mount", base_joint, body, mount, pin.FrameType.OP_FRAME)
    )
    return pin.appendModel(model, arm, mount_frame, pin.SE3.Identity())
