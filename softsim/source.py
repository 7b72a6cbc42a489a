"""User files in, validated models out, every problem reported at its ``file:line:col``.

softsim's input files (robot descriptions, scenarios) are YAML read in three steps:

1. :func:`load_document` reads the file as UTF-8 (:func:`read_text`: a byte that is not UTF-8 is
   refused at its line and column) and parses it with ruamel.yaml. Any explicit YAML tag
   (``!!python/...``, ``!!str``, ``!custom``) is refused at the tag's position before anything is
   constructed, so a file can never build a Python object or run code; so is an alias that would
   expand the document past :data:`MAX_EXPANDED_VALUES` values (a "billion laughs" file would
   otherwise take forever to turn into plain data). Malformed YAML and duplicate keys are
   refused at the offending mark. The result is plain Python data (dict, list, str, int, float,
   bool, None) together with the line and column of every key and value.
2. :func:`validate` checks the data against a :class:`StrictModel` subclass and turns the first
   pydantic error into a :class:`~softsim.errors.SoftsimError` such as
   ``robot.yaml:12:7: gripper.fingers[1].length_m: must be > 0``.
3. :func:`load_model` does both.

Other user files (CSV data, URDF) are read with :func:`read_text` too, so every input file gets
the same errors for a missing file or one that is not UTF-8 text.
"""

from __future__ import annotations

import datetime
import io
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, GetCoreSchemaHandler, ValidationError
from pydantic_core import CoreSchema, PydanticKnownError, core_schema
from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq
from ruamel.yaml.error import MarkedYAMLError, YAMLError
from ruamel.yaml.events import (
    AliasEvent,
    CollectionEndEvent,
    CollectionStartEvent,
    MappingStartEvent,
    ScalarEvent,
)
from ruamel.yaml.scalarbool import ScalarBoolean

from softsim.errors import Location, SoftsimError

FieldPath = tuple[str | int, ...]
ModelT = TypeVar("ModelT", bound=BaseModel)
ROOT_FIELD = "document"  # the field path shown for problems with the file as a whole
MAX_EXPANDED_VALUES = 100_000
"""Most values (keys, scalars, lists, mappings) a YAML document may hold once its aliases are
expanded; the largest shipped file holds a few hundred."""


def _refusing_booleans_as_numbers(schema: Any, model_cls: type) -> Any:
    """``schema`` with every int and float check preceded by a refusal of booleans.

    Nested StrictModels are left as they are: their own schema has been through here already.
    """
    if isinstance(schema, list):
        return [_refusing_booleans_as_numbers(item, model_cls) for item in schema]
    if not isinstance(schema, dict):
        return schema
    if schema.get("type") == "model" and schema.get("cls") is not model_cls:
        return schema
    result = {key: value if key in ("metadata", "serialization") else _refusing_booleans_as_numbers(value, model_cls)
              for key, value in schema.items()}
    if result.get("type") in _BOOLEAN_CHECKS:
        return core_schema.no_info_before_validator_function(_BOOLEAN_CHECKS[result["type"]], result)
    return result


def _boolean_check(error_type: str):
    """A before-validator raising pydantic's own ``error_type`` for a boolean, so the error is
    located and worded like any other wrong type."""

    def refuse_boolean(value: Any) -> Any:
        if isinstance(value, bool):
            raise PydanticKnownError(error_type)
        return value

    return refuse_boolean


_BOOLEAN_CHECKS = {"int": _boolean_check("int_type"), "float": _boolean_check("float_type")}


class StrictModel(BaseModel):
    """Base of every softsim input model: unknown fields are errors, instances are frozen.

    NaN and infinity are refused too: no physical quantity in an input file may be either. So is
    a boolean where a number is expected (pydantic would read ``true`` as 1); an int is still a
    good float.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @classmethod
    def __get_pydantic_core_schema__(cls, source: type[BaseModel], handler: GetCoreSchemaHandler) -> CoreSchema:
        return _refusing_booleans_as_numbers(handler(source), cls)


def format_field_path(path: Sequence[str | int]) -> str:
    """Dotted field path with list indices in brackets, e.g. ``gripper.fingers[1].length_m``."""
    text = ""
    for part in path:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text


@dataclass(frozen=True)
class SourceDocument:
    """Plain data read from one YAML file, with the position of every key and value.

    ``value_marks`` and ``key_marks`` map a field path (tuple of keys and list indices) to a
    1-based (line, column); the root document's path is ``()``.
    """

    path: Path
    data: Any
    value_marks: dict[FieldPath, tuple[int, int]] = field(default_factory=dict)
    key_marks: dict[FieldPath, tuple[int, int]] = field(default_factory=dict)

    def locate(self, path: Sequence[str | int], *, key: bool = False) -> Location:
        """Location of the value at ``path`` (of its key when ``key``), else of its nearest parent."""
        path = tuple(path)
        if key and path in self.key_marks:
            return Location(self.path, *self.key_marks[path])
        while path:
            if path in self.value_marks:
                return Location(self.path, *self.value_marks[path])
            if path in self.key_marks:
                return Location(self.path, *self.key_marks[path])
            path = path[:-1]
        return Location(self.path, *self.value_marks.get((), (1, 1)))

    def error(self, path: Sequence[str | int], message: str, *, key: bool = False,
              kind: type[SoftsimError] = SoftsimError) -> SoftsimError:
        """A SoftsimError (or the subclass ``kind``) about the field at ``path``, located in this document."""
        return kind(message, self.locate(path, key=key), format_field_path(path) or ROOT_FIELD)


def file_stamps(paths) -> tuple:
    """(path, size, modification time in ns) of each file, None for one that is not there: a
    cache keyed on these sees a file edited since."""
    stamps = []
    for path in paths:
        try:
            status = os.stat(path)
        except OSError:
            stamps.append((str(path), None))
            continue
        stamps.append((str(path), status.st_size, status.st_mtime_ns))
    return tuple(stamps)


def read_text(path: str | Path) -> str:
    """The text of a user's file, decoded as UTF-8 (a leading byte-order mark dropped).

    A missing or unreadable file is a SoftsimError at the file; a byte that is not UTF-8 is one
    at its line and column (the column counts characters, as editors do).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise SoftsimError("file does not exist", Location(path)) from None
    except OSError as error:
        raise SoftsimError(f"cannot read file: {error.strerror or error}", Location(path)) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        good = data[:error.start].decode("utf-8-sig")
        line_start = good.rfind("\n") + 1
        where = Location(path, good.count("\n") + 1, len(good) - line_start + 1)
        raise SoftsimError(f"not UTF-8 text (byte 0x{data[error.start]:02x} at offset {error.start}); "
                           "save the file as UTF-8", where, ROOT_FIELD) from None


def load_document(path: str | Path) -> SourceDocument:
    """Read a YAML file as plain data with positions; refuse tags, alias bombs, duplicate keys,
    bad syntax and bytes that are not UTF-8."""
    return parse_document(read_text(path), path)


def parse_document(text: str, path: str | Path) -> SourceDocument:
    """Parse YAML ``text`` (named ``path`` in errors) as :func:`load_document` does."""
    path = Path(path)
    yaml = YAML(typ="rt", pure=True)
    yaml.allow_duplicate_keys = False
    try:
        _check_events(yaml, text, path)
        root = yaml.load(text)
    except MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        where = Location(path, mark.line + 1, mark.column + 1) if mark else Location(path)
        problem = error.problem or error.context or "malformed YAML"
        raise SoftsimError(f"malformed YAML: {problem}", where, ROOT_FIELD) from None
    except YAMLError as error:
        raise SoftsimError(f"malformed YAML: {error}", Location(path, 1, 1), ROOT_FIELD) from None
    document = SourceDocument(path, None)
    data = _to_plain(root, (), document)
    document.value_marks.setdefault((), (1, 1))
    return SourceDocument(path, data, document.value_marks, document.key_marks)


def _check_events(yaml: YAML, text: str, path: Path) -> None:
    """Raise at the first explicitly tagged node, or at the alias that expands the document past
    MAX_EXPANDED_VALUES; runs on parser events, before construction."""
    tracker = _EventPaths()
    sizes = _ExpandedSizes()
    for event in yaml.parse(text):
        node_path = tracker.path_of(event)
        mark = event.start_mark
        if isinstance(event, (ScalarEvent, CollectionStartEvent)) and event.tag is not None:
            raise SoftsimError(
                f"YAML tags are not allowed (found {str(event.tag)!r}); write plain values",
                Location(path, mark.line + 1, mark.column + 1),
                format_field_path(node_path) or ROOT_FIELD,
            )
        if sizes.add(event) > MAX_EXPANDED_VALUES and isinstance(event, AliasEvent):
            raise SoftsimError(
                f"the document holds more than {MAX_EXPANDED_VALUES} values once its aliases are "
                f"expanded (alias *{event.anchor} repeats its anchor's content); write fewer aliases",
                Location(path, mark.line + 1, mark.column + 1),
                format_field_path(node_path) or ROOT_FIELD,
            )


class _ExpandedSizes:
    """Counts the values a document holds with every alias replaced by its anchor's content."""

    def __init__(self) -> None:
        self.total = 0
        self._anchor_sizes: dict[str, int] = {}
        self._open: list[tuple[str | None, int]] = []  # per open collection: anchor, total before it

    def add(self, event: Any) -> int:
        """Count one parser event; return the running total."""
        if isinstance(event, CollectionEndEvent):
            anchor, total_before = self._open.pop()
            if anchor is not None:
                self._anchor_sizes[anchor] = self.total - total_before
        elif isinstance(event, CollectionStartEvent):
            self._open.append((event.anchor, self.total))
            self.total += 1
        elif isinstance(event, AliasEvent):
            self.total += self._anchor_sizes.get(event.anchor, 1)
        elif isinstance(event, ScalarEvent):
            self.total += 1
        return self.total


class _EventPaths:
    """Follows parser events and tells the field path of each node event."""

    def __init__(self) -> None:
        # per open collection: [path, is_mapping, expecting_key, current key or next index]
        self._stack: list[list[Any]] = []

    def path_of(self, event: Any) -> FieldPath:
        """Field path of the node ``event`` starts (the parent's path for a mapping key)."""
        if isinstance(event, CollectionEndEvent):
            self._stack.pop()
            self._node_done()
            return ()
        if not isinstance(event, (ScalarEvent, CollectionStartEvent, AliasEvent)):
            return ()
        if not self._stack:
            path: FieldPath = ()
        else:
            parent_path, is_mapping, expecting_key, slot = self._stack[-1]
            if is_mapping and expecting_key:
                path = parent_path
                if isinstance(event, ScalarEvent):
                    self._stack[-1][3] = event.value
            else:
                path = parent_path + (slot,)
        if isinstance(event, CollectionStartEvent):
            self._stack.append([path, isinstance(event, MappingStartEvent), True, 0])
        else:
            self._node_done()
        return path

    def _node_done(self) -> None:
        """Advance the enclosing collection past one finished node."""
        if not self._stack:
            return
        top = self._stack[-1]
        if top[1]:
            top[2] = not top[2]
        else:
            top[3] += 1


def _to_plain(node: Any, path: FieldPath, document: SourceDocument) -> Any:
    """Convert ruamel round-trip data to plain Python, recording positions in ``document``."""
    if isinstance(node, CommentedMap):
        result = {}
        for key, value in node.items():
            if not isinstance(key, (str, int, float, bool)) or key is None:
                line, col = node.lc.key(key)
                raise SoftsimError(
                    "mapping keys must be plain words or numbers",
                    Location(document.path, line + 1, col + 1),
                    format_field_path(path) or ROOT_FIELD,
                )
            plain_key = str(key) if not isinstance(key, bool) else str(key).lower()
            key_line, key_col = node.lc.key(key)
            value_line, value_col = node.lc.value(key)
            document.key_marks[path + (plain_key,)] = (key_line + 1, key_col + 1)
            document.value_marks[path + (plain_key,)] = (value_line + 1, value_col + 1)
            result[plain_key] = _to_plain(value, path + (plain_key,), document)
        return result
    if isinstance(node, CommentedSeq):
        result = []
        for index, item in enumerate(node):
            line, col = node.lc.item(index)
            document.value_marks[path + (index,)] = (line + 1, col + 1)
            result.append(_to_plain(item, path + (index,), document))
        return result
    if isinstance(node, (bool, ScalarBoolean)):
        return bool(node)
    if isinstance(node, int):
        return int(node)
    if isinstance(node, float):
        return float(node)
    if isinstance(node, str):
        return str(node)
    if isinstance(node, (datetime.date, datetime.datetime)):
        return node.isoformat()
    if node is None:
        return None
    raise document.error(path, f"unsupported YAML value {node!r}")


def validate(model_cls: type[ModelT], document: SourceDocument) -> ModelT:
    """Validate ``document.data`` against ``model_cls``; the first error becomes a SoftsimError."""
    try:
        return model_cls.model_validate(document.data)
    except ValidationError as error:
        raise _first_error(error, document) from None


def load_model(model_cls: type[ModelT], path: str | Path) -> ModelT:
    """Load the YAML file at ``path`` and validate it as ``model_cls``."""
    return validate(model_cls, load_document(path))


def _first_entry(error: ValidationError) -> dict[str, Any]:
    """pydantic's first error entry, an unknown field first: a misspelt required field is also a
    missing one, and the misspelling is what to fix."""
    entries = error.errors(include_url=False)
    return next((e for e in entries if e["type"] == "extra_forbidden"), entries[0])


def first_problem(error: ValidationError, data: Any) -> tuple[str, str]:
    """(field path, plain message) of the first problem in ``data``, validated from no file
    (values a bench assembles from its options)."""
    entry = _first_entry(error)
    return format_field_path(_data_path(entry["loc"], data, missing=entry["type"] == "missing")), _plain_message(entry)


def _first_error(error: ValidationError, document: SourceDocument) -> SoftsimError:
    """Turn pydantic's first error entry into a located SoftsimError in plain words."""
    entries = error.errors(include_url=False)
    entry = _first_entry(error)
    kind = entry["type"]
    path = _data_path(entry["loc"], document.data, missing=kind == "missing")
    message = _plain_message(entry)
    field_path = format_field_path(path) or ROOT_FIELD
    if kind == "missing" and isinstance(entry["loc"][-1], int):  # a fixed-length list cut short
        given = len(_value_at(document.data, path))
        absent = sum(1 for e in entries if e["type"] == "missing" and e["loc"][:-1] == entry["loc"][:-1])
        message = f"must have {given + absent} items (got {given})"
        return SoftsimError(message, document.locate(path), field_path)
    if kind == "missing":
        return SoftsimError(message, document.locate(path[:-1]), field_path)
    if kind == "extra_forbidden":
        return SoftsimError(message, document.locate(path, key=True), field_path)
    return SoftsimError(message, document.locate(path), field_path)


def _data_path(loc: Sequence[str | int], data: Any, *, missing: bool) -> FieldPath:
    """Map pydantic's error location onto the data, dropping union/discriminator tag entries."""
    path: list[str | int] = []
    current = data
    for index, part in enumerate(loc):
        last = index == len(loc) - 1
        if isinstance(current, dict) and isinstance(part, str) and part in current:
            path.append(part)
            current = current[part]
        elif isinstance(current, list) and isinstance(part, int) and 0 <= part < len(current):
            path.append(part)
            current = current[part]
        elif last and missing and isinstance(part, str):
            path.append(part)
    return tuple(path)


def _value_at(data: Any, path: FieldPath) -> Any:
    """The part of the loaded data at ``path``."""
    for part in path:
        data = data[part]
    return data


def _plain_message(entry: dict[str, Any]) -> str:
    """A short message saying what is wrong, in plain words."""
    kind = entry["type"]
    ctx = entry.get("ctx") or {}
    value = entry.get("input")
    if kind == "extra_forbidden":
        return f"unknown field {str(entry['loc'][-1])!r}"
    if kind == "missing":
        return "field required"
    if kind == "greater_than":
        return f"must be > {ctx.get('gt')} (got {value!r})"
    if kind == "greater_than_equal":
        return f"must be >= {ctx.get('ge')} (got {value!r})"
    if kind == "less_than":
        return f"must be < {ctx.get('lt')} (got {value!r})"
    if kind == "less_than_equal":
        return f"must be <= {ctx.get('le')} (got {value!r})"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')} (got {value!r})"
    if kind in ("float_type", "float_parsing", "int_type", "int_parsing", "int_from_float"):
        wanted = "a number" if kind.startswith("float") else "a whole number"
        return f"must be {wanted} (got {_described(value)})"
    if kind in ("string_type",):
        return f"must be text (got {_described(value)})"
    if kind in ("bool_type", "bool_parsing"):
        return f"must be true or false (got {value!r})"
    if kind in ("list_type", "tuple_type"):
        return f"must be a list (got {_type_name(value)})"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return f"must be a mapping of fields (got {_type_name(value)})"
    if kind == "too_short":
        return f"must have at least {_items(ctx.get('min_length'))} (got {ctx.get('actual_length')})"
    if kind == "too_long":
        return f"must have at most {_items(ctx.get('max_length'))} (got {ctx.get('actual_length')})"
    if kind == "string_pattern_mismatch":
        allowed = re.fullmatch(r"\^\[(.*)\][+*]\$", str(ctx.get("pattern")))
        if allowed:
            return f"must use only the characters {allowed.group(1)} (got {value!r})"
        return f"must match the pattern {ctx.get('pattern')} (got {value!r})"
    if kind == "finite_number":
        return "must be a finite number"
    if kind == "union_tag_invalid":
        return f"must be one of {ctx.get('expected_tags')} (got {ctx.get('tag')!r})"
    if kind == "union_tag_not_found":
        return f"field {ctx.get('discriminator')} required"
    if kind == "value_error":
        return str(entry["msg"]).removeprefix("Value error, ")
    return str(entry["msg"])


def _items(count: Any) -> str:
    return f"{count} item" if count == 1 else f"{count} items"


def _described(value: Any) -> str:
    """A wrong value as a YAML user would name it: ``a boolean true``, ``text 'abc'``."""
    if isinstance(value, bool):
        return f"a boolean {str(value).lower()}"
    return f"{_type_name(value)} {value!r}"


def _type_name(value: Any) -> str:
    """How a YAML user would name the type of ``value``."""
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float)):
        return "number" if not (isinstance(value, float) and math.isnan(value)) else "nan"
    if isinstance(value, str):
        return "text"
    if isinstance(value, list):
        return "list"
    if isinstance(value, dict):
        return "mapping"
    if value is None:
        return "null"
    return type(value).__name__


def dump_model(model: BaseModel) -> str:
    """A validated model as YAML text: plain data, every default written out, loadable again."""
    yaml = YAML(typ="safe", pure=True)
    yaml.default_flow_style = None
    yaml.sort_base_mapping_type_on_output = False
    stream = io.StringIO()
    yaml.dump(model.model_dump(mode="json"), stream)
    return stream.getvalue()
