"""YAML and JSON text read strictly, the same way for plans and configs (the only YAML
loader of mmtrack).

* YAML numbers follow YAML 1.2: ``1e5`` and ``1.0e5`` are numbers (PyYAML's YAML 1.1 rules
  read them as strings; only ``1.0e+5`` parsed);
* a key given twice in one mapping is an error, in YAML and in JSON (the last one silently
  won), with its line;
* YAML never constructs objects (safe loading only), has no aliases, and neither YAML nor
  JSON nests deeper than :data:`MAX_DEPTH` (bounded work for any input);
* files are UTF-8, with or without the byte-order mark spreadsheet programs write.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import yaml

from mmtrack.errors import InputError, IOFailure

# YAML 1.2 core-schema floats with an exponent and no dot (the 1.1 resolver needs the dot)
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$")


MAX_DEPTH = 64  # nesting of YAML and JSON collections: plans and configs need 4


class _StrictLoader(yaml.SafeLoader):
    """Safe loading with YAML 1.2 exponent floats and duplicate keys refused; no aliases
    (``*name``: a "billion laughs" file expands a few lines into gigabytes) and at most
    :data:`MAX_DEPTH` levels of nesting (deeper ones exhaust the recursion)."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.events.AliasEvent):
            raise yaml.composer.ComposerError(
                None, None, "aliases (*name) are not allowed", self.peek_event().start_mark
            )
        depth = getattr(self, "_depth", 0)
        if depth >= MAX_DEPTH:
            raise yaml.composer.ComposerError(
                None, None, f"nested deeper than {MAX_DEPTH} levels", self.peek_event().start_mark
            )
        self._depth = depth + 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth = depth

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep) if _is_text(key_node) else None
            if not isinstance(key, str):
                raise yaml.constructor.ConstructorError(
                    None, None, "a mapping key must be text (quote it)", key_node.start_mark
                )
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _is_text(node: yaml.Node) -> bool:
    return isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:str"


def _bounded_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    """A YAML integer within ±2^63 (a 400-digit one overflowed a float field, a 5000-digit
    one Python's integer-string limit)."""
    digits = str(node.value).lstrip("+-").replace("_", "")
    if len(digits) > MAX_INT_DIGITS:
        raise yaml.constructor.ConstructorError(
            None, None, f"integer of {len(digits)} digits out of range", node.start_mark
        )
    value = yaml.SafeLoader.construct_yaml_int(loader, node)
    if abs(value) >= 2**63:
        raise yaml.constructor.ConstructorError(
            None, None, "integer out of range (beyond ±2^63)", node.start_mark
        )
    return int(value)


MAX_INT_DIGITS = 64  # any base: 0b… of 64 bits
_StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))
_StrictLoader.add_constructor("tag:yaml.org,2002:int", _bounded_int)


MAX_INPUT_BYTES = 256 << 20
"""Largest input mmtrack reads into memory (a 100 000-row plan is ~15 MB): ``/dev/zero``,
an endless FIFO or stdin fed forever stop here."""


def read_bytes(path: Path, what: str) -> bytes:
    """The bytes of the file at ``path``, at most :data:`MAX_INPUT_BYTES`; :class:`IOFailure`
    names ``what`` it is."""
    try:
        return read_at_most(path, what)
    except OSError as exc:
        raise IOFailure(f"{path}: cannot read {what} ({exc.strerror})") from exc


def read_at_most(path: Path, what: str) -> bytes:
    """The bytes of ``path``, at most :data:`MAX_INPUT_BYTES` (:class:`IOFailure` beyond);
    an ``OSError`` is the caller's to name."""
    with Path(path).open("rb") as f:
        return bounded(f.read(MAX_INPUT_BYTES + 1), str(path), what)


def read_stream(stream: BinaryIO, what: str) -> bytes:
    """The bytes of standard input (or another ``stream``), at most :data:`MAX_INPUT_BYTES`."""
    return bounded(stream.read(MAX_INPUT_BYTES + 1), "<stdin>", what)


def bounded(data: bytes, source: str, what: str) -> bytes:
    if len(data) > MAX_INPUT_BYTES:
        raise IOFailure(
            f"{source}: {what} larger than {MAX_INPUT_BYTES >> 20} MiB (mmtrack reads at most that)"
        )
    return data


def decode_text(raw: bytes, source: str) -> str:
    """UTF-8 text of ``raw`` (a leading byte-order mark dropped); :class:`InputError` if not."""
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{source}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}; "
            "save the file as UTF-8)"
        ) from exc


def load_yaml_text(text: str) -> Any:
    """The data of YAML ``text`` (one document; a trailing ``---`` is allowed); raises
    :class:`yaml.YAMLError` on bad YAML, a duplicate key or several documents."""
    documents = load_yaml_documents(text)
    if len(documents) > 1:
        raise yaml.YAMLError(f"{len(documents)} documents separated by '---', expected one")
    return documents[0] if documents else None


def yaml_problem(exc: yaml.YAMLError) -> str:
    """What is wrong with a YAML text and where (line and column), without quoting it (the
    file may be one the user did not mean to show: a secrets file named as a robot)."""
    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        return f"{where}{exc.problem or exc.context or 'not YAML'}"
    return str(exc)


def load_yaml_documents(text: str) -> list[Any]:
    """The non-empty documents of a YAML stream (``ros2 topic echo`` ends each message
    with ``---``); raises :class:`yaml.YAMLError` on bad YAML or a duplicate key."""
    return [d for d in yaml.load_all(text, Loader=_StrictLoader) if d is not None]


def _unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def load_json_text(text: str) -> Any:
    """The data of JSON ``text``; raises :class:`ValueError` on bad JSON, a duplicate key or
    nesting deeper than :data:`MAX_DEPTH`."""
    depth = level = 0
    for match in re.finditer(r'"(?:[^"\\]|\\.)*"|[\[\]{}]', text):  # strings skipped
        token = match.group()
        if token in "[{":
            level += 1
            depth = max(depth, level)
        elif token in "]}":
            level -= 1
        if depth > MAX_DEPTH:
            raise ValueError(f"nested deeper than {MAX_DEPTH} levels (offset {match.start()})")
    return json.loads(text, object_pairs_hook=_unique)


def to_json(data: Any, indent: int | None = None) -> str:
    """One JSON document (RFC 8259), newline-terminated: NaN and infinities become null
    (JSON has no NaN), numpy values plain numbers."""
    return json.dumps(_clean(data), indent=indent, allow_nan=False) + "\n"


def _clean(data: Any) -> Any:
    if isinstance(data, dict):
        return {str(k): _clean(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [_clean(v) for v in data]
    if isinstance(data, np.ndarray):
        return _clean(data.tolist())
    if isinstance(data, np.generic):
        return _clean(data.item())
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data
