"""Atomic file output: a temp file in the target's folder, fsync, ``os.replace``.

A crash, Ctrl-C or SIGTERM never leaves a half-written file under the target
name nor a temp file beside it, and an existing target is only replaced when
the caller allows it. A symlink is written through (its target is replaced,
the link stays); a FIFO, device node, folder or socket is never replaced.
"""

from __future__ import annotations

import contextlib
import os
import stat
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from mmtrack.errors import IOFailure

_KINDS = {
    stat.S_IFDIR: "a folder",
    stat.S_IFIFO: "a FIFO",
    stat.S_IFCHR: "a device",
    stat.S_IFBLK: "a device",
    stat.S_IFSOCK: "a socket",
}


def resolve_target(path: Path) -> Path:
    """The file a write to ``path`` replaces: a symlink's final target, else ``path``."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def check_target(path: Path, overwrite: bool) -> None:
    """Refuse what a write to ``path`` must not do, before any work is done.

    Refused: an existing file without ``overwrite``, anything but a regular
    file (even with ``overwrite``), a missing or unwritable folder.
    """
    target = resolve_target(Path(path))
    try:
        mode = target.stat().st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise IOFailure(f"{path}: cannot check the output ({exc.strerror})") from exc
    if mode is not None and not stat.S_ISREG(mode):
        kind = _KINDS.get(stat.S_IFMT(mode), "not a regular file")
        raise IOFailure(
            f"{path}: is {kind}, not a regular file: mmtrack never replaces it "
            "(write to a file, or use -o - and redirect)"
        )
    if mode is not None and not overwrite:
        raise IOFailure(f"{path}: already exists (use --force to overwrite)")
    folder = target.parent
    if not folder.is_dir():
        raise IOFailure(f"{folder}: no such folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise IOFailure(f"{folder}: folder is not writable")


def check_stdout_binary() -> None:
    """Refuse binary output to a terminal (checked before the work, again at write time)."""
    if sys.stdout.isatty():
        raise IOFailure("refusing to write binary HDF5 to a terminal: use -o FILE or a pipe")


@contextlib.contextmanager
def atomic_path(path: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it into place if the block succeeds."""
    path = Path(path)
    check_target(path, overwrite)
    target = resolve_target(path)
    try:  # a short temp name: a target name of 255 bytes still works
        fd, tmp_name = tempfile.mkstemp(prefix=".mmtrack-", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise IOFailure(f"{path}: cannot create a file here ({exc.strerror})") from exc
    os.close(fd)
    tmp = Path(tmp_name)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
        yield tmp
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        raise IOFailure(f"{path}: write failed ({exc.strerror})") from exc
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


@contextlib.contextmanager
def binary_stdout() -> Iterator[Path]:
    """Yield a temp path whose content is copied to stdout when the block succeeds."""
    check_stdout_binary()
    fd, tmp_name = tempfile.mkstemp(prefix="mmtrack-", suffix=".h5")
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        sys.stdout.flush()
        sys.stdout.buffer.write(tmp.read_bytes())
        sys.stdout.buffer.flush()
    except OSError as exc:
        raise IOFailure(f"stdout: write failed ({exc.strerror})") from exc
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
