"""What an HDF5 file must be for mmtrack to read it: self-contained and bounded.

mmtrack reads runs and references that may come from somebody else. HDF5 can make a
dataset read from *another* file (external storage, virtual datasets, external links),
point a name elsewhere (soft links), decode through plugin filters, or declare a dataset
far larger than what it stores. A file is refused (:class:`IOFailure`, exit 5, naming the
object) unless every object is a group or a dataset stored inside the file, with only the
filters mmtrack writes or HDF5 builds in, and of a bounded size.
"""

from __future__ import annotations

import h5py

from mmtrack.errors import IOFailure

ALLOWED_FILTERS = {
    1: "deflate",
    2: "shuffle",
    3: "fletcher32",
    4: "szip",
    5: "nbit",
    6: "scaleoffset",
}
"""HDF5's built-in filters (mmtrack writes deflate only): no plugin is ever loaded."""

MAX_DATASET_BYTES = 1 << 30
"""Largest dataset mmtrack reads (1 GiB; a 10-hour run at 50 Hz is ~150 MB)."""


def check_file(f: h5py.File, label: str) -> None:
    """Refuse ``f`` (shown as ``label``) unless it is self-contained and bounded."""
    _check_group(f, label)


def _check_group(group: h5py.Group, label: str) -> None:
    for name in group:
        link = group.get(name, getlink=True)
        path = f"{group.name.rstrip('/')}/{name}"
        if isinstance(link, h5py.ExternalLink):
            raise IOFailure(f"{label}: {path} is an external link: mmtrack reads only this file")
        if isinstance(link, h5py.SoftLink):
            raise IOFailure(f"{label}: {path} is a soft link: mmtrack reads only stored objects")
        item = group[name]
        if isinstance(item, h5py.Group):
            _check_group(item, label)
        elif isinstance(item, h5py.Dataset):
            _check_dataset(item, path, label)


def _check_dataset(ds: h5py.Dataset, path: str, label: str) -> None:
    if ds.is_virtual:
        raise IOFailure(f"{label}: {path} is a virtual dataset: mmtrack reads only stored data")
    if ds.external:
        raise IOFailure(f"{label}: {path} keeps its data in another file (external storage)")
    plist = ds.id.get_create_plist()
    for k in range(plist.get_nfilters()):
        code = plist.get_filter(k)[0]
        if code not in ALLOWED_FILTERS:
            raise IOFailure(f"{label}: {path} uses HDF5 filter {code}, which mmtrack does not read")
    size = ds.size * ds.dtype.itemsize
    if size > MAX_DATASET_BYTES:
        raise IOFailure(
            f"{label}: {path} declares {size / 2**30:.1f} GiB (at most "
            f"{MAX_DATASET_BYTES / 2**30:.0f} GiB): damaged or not an mmtrack file"
        )
