"""Reading a YAML file someone else wrote: limits checked while it is read, never after.

Every YAML file the CLI and the daemon read (mission, obstacle and daemon config files) goes
through :func:`load_yaml_file`, which reads it once and stops at the first limit it passes:

| limit | default | why |
|---|---|---|
| file size | 8 MiB | checked on the open file before a byte is parsed (a 50 MB file costs nothing) |
| values (scalars, lists and mappings) | 500,000 | about 35,000 flow-style boxes; keeps the parse near 1 s |
| items in one list or mapping | 100,000 | |
| nesting depth | 32 | the files are 4 levels deep; libyaml and Python recurse on deep nesting |
| one scalar | 4,096 characters | a name, an id, a path; a 50 MB name is refused |
| aliases and anchors (`&a`, `*a`) | refused | the "billion laughs" expand an alias bomb into gigabytes |
| duplicate keys | refused, with both lines | YAML lets the last one win silently |
| explicit tags (`!!python/...`, `!!binary`) | refused | none of our files need one |
| documents per file | 1 | |

Parsing uses libyaml's event parser (`CSafeLoader`) when PyYAML has it, else the pure-Python
one, and builds the Python values from the events itself with an explicit stack (no recursion),
so every limit holds at the event it is passed. Plain scalars resolve as PyYAML's safe loader
resolves them (YAML 1.1), except that a YAML 1.2 number such as `1.0e9` or `1e9`, which
YAML 1.1 reads as a string, is read as the number it is meant to be.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

try:  # libyaml's parser: ~10x faster than the pure-Python one
    from yaml import CSafeLoader as _Loader
except ImportError:  # pragma: no cover - PyYAML built without libyaml
    from yaml import SafeLoader as _Loader  # type: ignore[assignment]


@dataclass(frozen=True)
class YamlLimits:
    max_bytes: int = 8 * 1024 * 1024
    max_values: int = 500_000
    max_items: int = 100_000  # in one list or mapping
    max_depth: int = 32
    max_scalar_chars: int = 4096


YAML_LIMITS = YamlLimits()

_CORE_TAGS = {"tag:yaml.org,2002:" + t for t in ("str", "int", "float", "bool", "null", "seq", "map")}
_PLAIN_INT = re.compile(r"-?(?:0|[1-9][0-9]*)$")  # what YAML 1.1 also reads as a decimal int
_PLAIN_DECIMAL = re.compile(r"-?[0-9]+\.[0-9]+$")  # and as a float
_YAML12_FLOAT = re.compile(r"[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$")


class YamlInputError(ValueError):
    """A YAML file that is unreadable, malformed or over a limit; the message names the file and line."""


def excerpt(value: Any, max_chars: int = 60) -> str:
    """repr(value) cut to `max_chars`, for error messages about values of any size."""
    if isinstance(value, (list, dict)) and len(value) > 20:  # do not render a huge value to cut it
        return f"<a {type(value).__name__} of {len(value)} items>"
    text = repr(value)
    return text if len(text) <= max_chars else text[: max_chars - 3] + "..."


def _line(event: Any) -> int:
    return event.start_mark.line + 1 if event.start_mark is not None else 0


class _Resolver(_Loader):  # type: ignore[misc, valid-type]
    """The safe loader's scalar resolution and construction, applied to one scalar at a time."""

    def __init__(self) -> None:
        super().__init__("")

    def scalar(self, event: yaml.ScalarEvent) -> Any:
        value = event.value
        if event.tag is None and event.implicit[0] and value:  # plain: the common cases without regexes
            if _PLAIN_INT.match(value):
                return int(value)
            if _PLAIN_DECIMAL.match(value):
                return float(value)
            if value[0] not in self.yaml_implicit_resolvers:  # no implicit type starts so: a string
                return value
        if event.tag not in (None, "!") and event.tag not in _CORE_TAGS:
            raise ValueError(f"the tag {event.tag!r} is not allowed here")
        tag = event.tag if event.tag not in (None, "!") else self.resolve(yaml.ScalarNode, event.value, event.implicit)
        node = yaml.ScalarNode(tag, event.value, event.start_mark, event.end_mark, event.style)
        if tag == "tag:yaml.org,2002:str":
            if event.implicit[0] and _YAML12_FLOAT.match(event.value):  # 1.0e9: a number in YAML 1.2
                return float(event.value.replace("_", ""))
            return event.value
        if tag not in _CORE_TAGS:  # e.g. an implicit timestamp (2024-01-01): keep the text
            return event.value
        return self.yaml_constructors[tag](self, node)


def read_regular_file(path: Path, max_bytes: int, kind: str, error: type[ValueError]) -> bytes:
    """The bytes of `path` (a `kind`, e.g. "YAML file"), or `error` saying in one line why not.

    The file is checked with stat() BEFORE it is opened: opening a named pipe to read waits for a
    writer (forever), so a pipe or device must be refused without opening it. It is then opened
    non-blocking and checked again, in case it was swapped in between."""
    try:
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise error(f"{path}: is a folder, not a {kind}")
        if not stat.S_ISREG(info.st_mode):
            raise error(f"{path}: not a regular file (a pipe or device); give a {kind}")
        if info.st_size > max_bytes:
            raise error(f"{path}: {info.st_size:,} bytes is above the limit of {max_bytes:,} bytes for a {kind}")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise error(f"{path}: not a regular file (a pipe or device); give a {kind}")
            data = f.read(max_bytes + 1)
    except FileNotFoundError:
        raise error(f"{path}: file not found") from None
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:  # grew while read
        raise error(f"{path}: above the limit of {max_bytes:,} bytes for a {kind}")
    return data


def _open_limited(path: Path, limits: YamlLimits) -> str:
    data = read_regular_file(path, limits.max_bytes, "YAML file", YamlInputError)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise YamlInputError(f"{path}: not UTF-8 text (byte {exc.start}: {data[exc.start:exc.start + 1]!r})") from None


def load_yaml_file(path: str | os.PathLike, limits: YamlLimits = YAML_LIMITS) -> Any:
    """The one YAML document of `path` as plain Python values (dict, list, str, int, float, bool, None).

    Raises YamlInputError naming the file (and line) for a missing, unreadable, malformed or
    too large file, an alias, a duplicate key, an explicit tag or a second document.
    An empty file gives None.
    """
    path = Path(path)
    text = _open_limited(path, limits)
    try:
        return _build(text, limits)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise YamlInputError(f"{path}: malformed YAML{where}: {problem}") from None
    except _Refused as exc:
        field = f" ({exc.field})" if exc.field else ""
        raise YamlInputError(f"{path}: line {exc.line}{field}: {exc.what}") from None


class _Refused(Exception):
    def __init__(self, line: int, what: str, field: str | None = None) -> None:
        self.line, self.what, self.field = line, what, field


def _field_path(stack: list[Any]) -> str:
    """Where the parser is, as a field path (vehicles[0].goal), from the open lists and mappings."""
    parts = []
    for container in stack:
        if type(container) is list:
            parts.append(f"[{len(container)}]")
        elif container.key is not _Mapping._NO_KEY and isinstance(container.key, (str, int, float)):
            parts.append(f".{str(container.key)[:40]}")
    path = "".join(parts).lstrip(".")
    return path if len(path) <= 80 else path[:77] + "..."


class _Mapping:
    """A mapping being built: its dict, the line of each key, and the key waiting for its value."""

    __slots__ = ("value", "lines", "key", "key_line")
    _NO_KEY = object()

    def __init__(self) -> None:
        self.value: dict = {}
        self.lines: dict = {}
        self.key: Any = _Mapping._NO_KEY
        self.key_line = 0

    def add(self, item: Any, event: Any) -> None:
        if self.key is _Mapping._NO_KEY:
            if isinstance(item, (list, dict)):
                raise _Refused(_line(event), "a list or mapping as a key is not allowed")
            if item in self.lines:
                raise _Refused(_line(event), f"duplicate key {excerpt(item)} (first at line {_line(self.lines[item])}); "
                                     "remove one: YAML would silently keep the last")
            self.key, self.key_line = item, event
        else:
            self.value[self.key] = item
            self.lines[self.key] = self.key_line
            self.key = _Mapping._NO_KEY


def _build(text: str, limits: YamlLimits) -> Any:
    """The document's values from the parser's events, with an explicit stack (no recursion)."""
    resolver = _Resolver()
    parser = _Loader(text)
    stack: list[Any] = []  # open lists and _Mappings
    values = documents = 0
    result: Any = None
    scalar_event, end_events = yaml.ScalarEvent, (yaml.SequenceEndEvent, yaml.MappingEndEvent)
    starts = (yaml.SequenceStartEvent, yaml.MappingStartEvent)
    try:
        while True:
            event = parser.get_event()
            kind = type(event)
            if kind is scalar_event:
                if event.anchor is not None:
                    raise _Refused(_line(event), f"anchors (&{event.anchor[:20]}) and aliases are not allowed")
                if len(event.value) > limits.max_scalar_chars:
                    raise _Refused(_line(event), f"a value of {len(event.value):,} characters is above the limit "
                                                 f"of {limits.max_scalar_chars:,}")
                try:
                    item = resolver.scalar(event)
                except (ValueError, yaml.YAMLError) as exc:
                    raise _Refused(_line(event), f"{excerpt(event.value)}: {exc}") from None
            elif kind in starts:
                if event.anchor is not None:
                    raise _Refused(_line(event), f"anchors (&{event.anchor[:20]}) and aliases are not allowed")
                if event.tag not in (None, "!") and event.tag not in _CORE_TAGS:
                    raise _Refused(_line(event), f"the tag {excerpt(event.tag)} is not allowed here")
                if len(stack) >= limits.max_depth:
                    raise _Refused(_line(event), f"nested more than {limits.max_depth} levels deep (the limit)")
                stack.append([] if kind is yaml.SequenceStartEvent else _Mapping())
                values += 1
                continue
            elif kind in end_events:
                done = stack.pop()
                item = done if type(done) is list else done.value
                values -= 1  # counted at its start
            elif kind is yaml.AliasEvent:
                raise _Refused(_line(event), f"aliases (*{event.anchor[:20]}) are not allowed")
            elif kind is yaml.DocumentStartEvent:
                documents += 1
                if documents > 1:
                    raise _Refused(_line(event), "a second YAML document; one per file")
                continue
            elif kind is yaml.StreamEndEvent:
                return result
            else:
                continue
            values += 1
            if values > limits.max_values:
                raise _Refused(_line(event), f"more than {limits.max_values:,} values in the file (the limit)")
            if not stack:
                result = item
                continue
            top = stack[-1]
            if type(top) is list:
                top.append(item)
                if len(top) > limits.max_items:
                    raise _Refused(_line(event), f"more than {limits.max_items:,} items in one list (the limit)",
                                   _field_path(stack[:-1]))
            else:
                top.add(item, event)
                if len(top.value) > limits.max_items:
                    raise _Refused(_line(event), f"more than {limits.max_items:,} keys in one mapping (the limit)",
                                   _field_path(stack[:-1]))
    except _Refused as exc:
        if exc.field is None:
            exc.field = _field_path(stack)
        raise
    finally:
        parser.dispose()
