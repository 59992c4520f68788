"""Loading and validating frozen parameter dataclasses from TOML tables.

Every field of a parameter dataclass carries a ``spec`` in its metadata (unit, range, help). The
generic loader checks presence, type and range, and raises ``ConfigError`` naming the file, the
dotted field and the offending value, so that no physics code ever sees an unchecked value.
The same metadata feeds the designer's form (units and limits shown next to each field).
"""
from __future__ import annotations

import copy
import dataclasses
import datetime
import functools
import math
import threading
import tomllib
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, get_args, get_origin, get_type_hints


class ConfigError(ValueError):
    """A bad input file or value. ``str()`` is one line naming file, field and value."""

    def __init__(self, file: str | Path | None, field_name: str, value: Any, message: str):
        self.file = str(file) if file is not None else "<input>"
        self.field = field_name
        self.value = value
        self.message = message
        shown = _show(value)
        where = f"{self.file}: " if self.file else ""
        if field_name:
            super().__init__(f"{where}{field_name} = {shown}: {message}")
        else:
            super().__init__(f"{where}{message}")


def _show(value: Any) -> str:
    if isinstance(value, tuple):
        value = list(value)  # as it is written in TOML
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


@dataclass(frozen=True)
class Spec:
    unit: str = ""
    lo: float | None = None          # inclusive lower bound
    hi: float | None = None          # inclusive upper bound
    lo_open: bool = False            # True: the lower bound itself is not allowed
    choices: tuple[str, ...] = ()
    help: str = ""


def param(default: Any = MISSING, *, unit: str = "", lo: float | None = None,
          hi: float | None = None, lo_open: bool = False, choices: tuple[str, ...] = (),
          help: str = "") -> Any:
    """A dataclass field with a validation ``Spec`` in its metadata."""
    meta = {"spec": Spec(unit, lo, hi, lo_open, choices, help)}
    if default is MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


def spec_of(f: dataclasses.Field) -> Spec:
    return f.metadata.get("spec", Spec())


def _check_number(value: Any, name: str, spec: Spec, file: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(file, name, value, "must be a number" + (f" [{spec.unit}]" if spec.unit else ""))
    x = float(value)
    if not math.isfinite(x):
        raise ConfigError(file, name, value, "must be finite")
    if spec.lo is not None and (x < spec.lo or (spec.lo_open and x == spec.lo)):
        rel = ">" if spec.lo_open else ">="
        raise ConfigError(file, name, value, f"must be {rel} {spec.lo:g}" + (f" {spec.unit}" if spec.unit else ""))
    if spec.hi is not None and x > spec.hi:
        raise ConfigError(file, name, value, f"must be <= {spec.hi:g}" + (f" {spec.unit}" if spec.unit else ""))
    return x


@functools.cache
def _shape(typ: Any) -> tuple[Any, tuple]:
    """(``get_origin``, ``get_args``) of an annotation, once per annotation."""
    return get_origin(typ), get_args(typ)


def convert(value: Any, typ: Any, name: str, spec: Spec, file: Any) -> Any:
    """Check and convert one TOML value to the annotated type."""
    origin, args = _shape(typ)
    if origin is type(None) or typ is type(None):
        return None
    if origin in (type(int | None),) or (origin is not None and type(None) in args):
        inner = [a for a in args if a is not type(None)]
        if value is None:
            return None
        return convert(value, inner[0], name, spec, file)
    if typ is float:
        return _check_number(value, name, spec, file)
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(file, name, value, "must be a whole number")
        return int(_check_number(value, name, spec, file))
    if typ is bool:
        if not isinstance(value, bool):
            raise ConfigError(file, name, value, "must be true or false")
        return value
    if typ is str:
        if not isinstance(value, str):
            raise ConfigError(file, name, value, "must be a string")
        if spec.choices and value not in spec.choices:
            raise ConfigError(file, name, value, "must be one of " + " | ".join(spec.choices))
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(file, name, value, f"must be a list of {len(args)} numbers")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(convert(v, args[0], f"{name}[{i}]", spec, file) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(file, name, value, f"must be a list of {len(args)} numbers")
        return tuple(convert(v, a, f"{name}[{i}]", spec, file) for i, (v, a) in enumerate(zip(value, args)))
    if dataclasses.is_dataclass(typ):
        if not isinstance(value, dict):
            raise ConfigError(file, name, value, "must be a table")
        return from_dict(typ, value, file, name)
    raise TypeError(f"unsupported field type {typ!r} for {name}")


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    """``get_type_hints`` of a parameter dataclass, resolved once per class (resolving the
    string annotations costs more than validating the values: a sweep loads a scenario per
    variant)."""
    return get_type_hints(cls)


@functools.cache
def _fields_plan(cls: type) -> tuple[frozenset[str], tuple[tuple[str, Any, Spec, bool], ...]]:
    """The init fields of a parameter dataclass, once per class: (their names, and per field
    (name, resolved annotation, spec, required))."""
    hints = _type_hints(cls)
    plan = tuple((f.name, hints[f.name], spec_of(f),
                  f.default is MISSING and f.default_factory is MISSING)  # type: ignore[misc]
                 for f in fields(cls) if f.init)
    return frozenset(name for name, *_ in plan), plan


class _Unkeyable(Exception):
    pass


def _value_key(v: Any) -> Any:
    """A hashable key that equals another value's only for the same value of the same type
    (-0.0 is not 0.0, nor 1 1.0, nor True 1; a NaN equals nothing, so it is never found)."""
    t = type(v)
    if t is float:   # itself (every other kind of value is a tuple), but for zeros
        return v if v else v.hex()
    if t is dict:
        return (dict, tuple([(k, _value_key(x)) for k, x in v.items()]))
    if t is str or t is int or t is bool or v is None:
        return (t, v)
    if t is list or t is tuple:
        return (t, tuple([_value_key(x) for x in v]))
    raise _Unkeyable


# Validated tables by content: a sweep or a Monte Carlo study builds one scenario per variant
# whose tables, but for the varied ones, are the same every time. The objects are frozen and
# their checks depend on the table alone (the file and prefix name an error, and an error is
# never kept), so the same table gives an equal object; it is handed out again.
_VALID_CACHE: dict[tuple, Any] = {}
_VALID_CACHE_MAX = 4096
_VALID_LOCK = threading.Lock()


def from_dict(cls: type, data: dict, file: Any = None, prefix: str = "") -> Any:
    """Build the frozen dataclass ``cls`` from a TOML table, validating every field (once per
    distinct table: ``_VALID_CACHE``)."""
    if not isinstance(data, dict):
        raise ConfigError(file, prefix, data, "must be a table")
    return cached_build(cls, data, lambda: _from_dict(cls, data, file, prefix))


def cached_build(kind: Any, data: Any, build: Callable[[], Any]) -> Any:
    """``build()``, or the object it gave before for an equal ``data`` of the same ``kind`` (the
    rule of ``from_dict``: ``build`` must depend on ``data`` alone and give a frozen object;
    an error is raised each time, never kept)."""
    try:
        key = (kind, _value_key(data))
    except _Unkeyable:   # a value no TOML file holds (a caller's own object): checked afresh
        return build()
    with _VALID_LOCK:
        hit = _VALID_CACHE.get(key)
    if hit is not None:
        return hit
    obj = build()
    with _VALID_LOCK:
        while len(_VALID_CACHE) >= _VALID_CACHE_MAX:
            _VALID_CACHE.pop(next(iter(_VALID_CACHE)))
        _VALID_CACHE[key] = obj
    return obj


def _from_dict(cls: type, data: dict, file: Any, prefix: str) -> Any:
    known, plan = _fields_plan(cls)
    extra = sorted(set(data) - known)
    if extra:
        name = f"{prefix}.{extra[0]}" if prefix else extra[0]
        raise ConfigError(file, name, data[extra[0]],
                          "unknown key (known: " + ", ".join(sorted(known)) + ")")
    values = {}
    for fname, hint, spec, required in plan:
        if fname not in data:
            if required:
                raise ConfigError(file, f"{prefix}.{fname}" if prefix else fname, None, "is missing")
            continue
        values[fname] = convert(data[fname], hint, f"{prefix}.{fname}" if prefix else fname, spec, file)
    obj = cls(**values)
    check = getattr(obj, "_validate", None)
    if check is not None:
        check(file, prefix)
    return obj


def to_dict(obj: Any) -> dict:
    """The TOML table of a parameter dataclass (None fields left out, tuples as lists)."""
    out: dict[str, Any] = {}
    for f in fields(obj):
        if not f.init:
            continue
        v = getattr(obj, f.name)
        if v is None:
            continue
        out[f.name] = _plain(v)
    return out


def _plain(v: Any) -> Any:
    if dataclasses.is_dataclass(v):
        return to_dict(v)
    if isinstance(v, tuple):
        return [_plain(a) for a in v]
    if isinstance(v, dict):
        return {k: _plain(a) for k, a in v.items()}
    return v


# Parsed TOML by file content: a sweep or a Monte Carlo study loads the same scenario and
# aircraft files once per variant. Keyed on the bytes themselves (not a modification time, whose
# granularity can hide a rewrite), so a changed file is always parsed afresh; callers get a copy.
_TOML_CACHE: dict[bytes, dict] = {}
_TOML_CACHE_MAX = 64
_TOML_LOCK = threading.Lock()   # the station's threads load files too


def read_toml(path: str | Path) -> dict:
    """Read a TOML file, turning I/O and syntax errors into ``ConfigError``."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ConfigError(p, "", None, "file not found") from None
    except IsADirectoryError:
        raise ConfigError(p, "", None, "is a directory, not a TOML file") from None
    except OSError as exc:
        raise ConfigError(p, "", None, f"cannot be read: {exc}") from None
    with _TOML_LOCK:
        parsed = _TOML_CACHE.get(data)
    if parsed is None:
        try:
            parsed = tomllib.loads(data.decode("utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(p, "", None, f"not valid TOML: {exc}") from None
        except UnicodeDecodeError as exc:
            raise ConfigError(p, "", None, f"cannot be read: {exc}") from None
        with _TOML_LOCK:
            while len(_TOML_CACHE) >= _TOML_CACHE_MAX:
                _TOML_CACHE.pop(next(iter(_TOML_CACHE)))
            _TOML_CACHE[data] = parsed
    return copy_tree(parsed)   # the cached table itself is never handed out nor changed


# values a TOML table holds that nothing can change in place (tomllib's dates and times are
# datetime objects, immutable too)
_IMMUTABLE = (str, int, float, bool, type(None), datetime.date, datetime.time, datetime.datetime)


def copy_tree(tree: Any) -> Any:
    """A deep copy of a table of tables, arrays and plain values, as ``copy.deepcopy`` gives, in a
    fraction of its time (a sweep copies its scenario and aircraft tables for every variant):
    dicts and lists are copied level by level, immutable values shared, and anything else
    deep-copied."""
    if isinstance(tree, dict):
        return {k: v if type(v) in _IMMUTABLE else copy_tree(v) for k, v in tree.items()}
    if isinstance(tree, list):
        return [v if type(v) in _IMMUTABLE else copy_tree(v) for v in tree]
    if type(tree) in _IMMUTABLE:
        return tree
    return copy.deepcopy(tree)


def parse_value(text: str) -> Any:
    """A command-line value: TOML syntax (numbers, booleans, lists, quoted strings), else a bare
    string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def set_dotted(data: dict, key: str, value: Any, file: Any = None) -> None:
    """Set ``a.b.c = value`` in nested dicts, creating tables as needed."""
    parts = key.split(".")
    if not all(parts):
        raise ConfigError(file, key, value, "is not a valid dotted key")
    node = data
    for i, part in enumerate(parts[:-1]):
        nxt = node.get(part)
        if nxt is None:
            nxt = {}
            node[part] = nxt
        if not isinstance(nxt, dict):
            raise ConfigError(file, ".".join(parts[: i + 1]), nxt, f"is not a table, cannot set {key}")
        node = nxt
    node[parts[-1]] = value
