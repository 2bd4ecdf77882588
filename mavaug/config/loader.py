"""The generic loader: TOML files into frozen dataclasses, validated, unknown keys rejected.

Every error is a :class:`ConfigError` that names the file, the key, the offending value and what
is allowed, so the CLI can print one line instead of a traceback.

A schema (:mod:`mavaug.config.vehicle`, :mod:`~mavaug.config.law`,
:mod:`~mavaug.config.scenario`) is a frozen dataclass whose fields are made with :func:`_f`: the
default plus its range or choices, kept in the field's metadata so that :func:`_build` checks
every value generically (choices may be a function returning them, read at load time: the law
kinds come from the law registry); a ``validate(file, prefix)`` method adds the checks across
fields. The underscored helpers are shared by the schema modules of this package only.

Files are found by :func:`resolve`: a path, or a name in the bundled ``configs/``
(:data:`CONFIG_DIR`).

Limits, so that no file can make a program hang or crash instead of answering with one line: a
file holds at most :data:`MAX_FILE_BYTES` (1 MiB; the bundled ones hold a few KiB), tables and
arrays nest at most :data:`MAX_DEPTH` levels (the schemas use 3), and an error message shows at
most :data:`VALUE_CHARS` characters of a value (a longer one is cut and its length given).
"""

from __future__ import annotations

import dataclasses
import math
import os
import reprlib
import tomllib
import types
import typing
from importlib import resources
from pathlib import Path

from mavaug.laws.settings import SettingsError, param


def config_dir() -> Path:
    """The bundled ``configs/`` directory, as a real directory on disk.

    The repository's top-level ``configs/`` is installed as the package ``mavaug.configs``
    (pyproject.toml), so it is found through :mod:`importlib.resources` in a wheel, an sdist
    install and an editable install alike. Imported from a checkout that was never installed
    (``python -m mavaug.cli`` in the repository), the sibling ``configs/`` is used. Should the
    resources not be plain files (a zip import), they are copied once into a temporary
    directory, because scenario files name their vehicle and laws by relative path.

    Returns
    -------
    Path
        The directory holding the bundled scenario, vehicle and law files.
    """
    try:
        res = resources.files("mavaug.configs")
    except ModuleNotFoundError:
        res = None
    if isinstance(res, Path) and res.is_dir():
        return res
    checkout = Path(__file__).resolve().parents[2] / "configs"
    if res is None or checkout.is_dir():
        return checkout
    import atexit
    import shutil
    import tempfile
    tmp = Path(tempfile.mkdtemp(prefix="mavaug-configs-"))
    atexit.register(shutil.rmtree, tmp, True)
    for item in res.iterdir():
        if item.is_file():
            (tmp / item.name).write_bytes(item.read_bytes())
    return tmp


#: The bundled configs (``paper-load`` -> CONFIG_DIR / "paper-load.toml"); see :func:`config_dir`.
CONFIG_DIR = config_dir()

Vec3 = tuple[float, float, float]


#: the largest config file read, bytes (1 MiB)
MAX_FILE_BYTES = 1 << 20
#: tables and arrays nested at most this deep (``[law.gamma]`` is 2 levels, ``[[events]]`` 2)
MAX_DEPTH = 16
#: characters of a value shown at most in an error message
VALUE_CHARS = 80
#: characters of a file name or key shown at most in an error message
NAME_CHARS = 200

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxdict, _REPR.maxlist, _REPR.maxtuple = 3, 6, 6, 6
_REPR.maxstring = _REPR.maxother = VALUE_CHARS


def shown(value, limit: int = VALUE_CHARS) -> str:
    """``value`` as an error message shows it: its repr (control characters escaped), cut to
    ``limit`` characters with ``... (N characters)`` (a string) or ``... (N items)`` (a list or
    table) when longer. Never builds the full repr of a large or deeply nested value.

    Parameters
    ----------
    value : object
        The value a file gave.
    limit : int
        The most characters shown.

    Returns
    -------
    str
        The text.
    """
    if isinstance(value, str):
        if len(value) <= limit:
            return repr(value)
        return f"{value[:limit]!r}... ({len(value)} characters)"
    text = _REPR.repr(value)
    if len(text) <= limit:
        return text
    size = f" ({len(value)} items)" if isinstance(value, (list, tuple, dict)) else ""
    return text[:limit] + "..." + size


def _name(text: str) -> str:
    """A file name or key path for a message: printable, at most :data:`NAME_CHARS`."""
    text = str(text)
    if len(text) <= NAME_CHARS and text.isprintable():
        return text
    body = repr(text[:NAME_CHARS])[1:-1]
    return body + (f"... ({len(text)} characters)" if len(text) > NAME_CHARS else "")


class ConfigError(ValueError):
    """A configuration file, key or value is not allowed.

    The message is one line: the file, the key, the value (see :func:`shown`) and what is
    allowed; ``file``, ``key`` and ``value`` keep what was given, in full.
    """

    def __init__(self, file: str, key: str, value: object, allowed: str):
        self.file, self.key, self.value, self.allowed = file, key, value, allowed
        super().__init__(f"{_name(file)}: key '{_name(key)}' = {shown(value)}: {allowed}")


# --------------------------------------------------------------------------------------------
# Field helpers: range metadata lives on the field so the loader can check it generically.


#: A dataclass field with its default and what is allowed: a number range [lo, hi] (open ends
#: with ``lo_open`` / ``hi_open``), or ``choices`` (a tuple, or a function returning one when a
#: file is loaded). The laws declare their own settings with the same helper.
_f = param


def _choices(m):
    c = m["choices"]
    return c() if callable(c) else c


def _range_text(m) -> str:
    if m["choices"] is not None:
        return "one of " + ", ".join(repr(c) for c in _choices(m))
    lo = "(" if m["lo_open"] else "["
    hi = ")" if m["hi_open"] else "]"
    a = "-inf" if m["lo"] is None else repr(m["lo"])
    b = "inf" if m["hi"] is None else repr(m["hi"])
    lo = "(" if m["lo"] is None else lo
    hi = ")" if m["hi"] is None else hi
    return f"allowed: a number in {lo}{a}, {b}{hi}"


def _check_num(file, key, x, m):
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ConfigError(file, key, x, "expected a number")
    x = float(x)
    if not math.isfinite(x):
        raise ConfigError(file, key, x, "expected a finite number")
    lo, hi = m["lo"], m["hi"]
    bad = (lo is not None and (x < lo or (m["lo_open"] and x == lo))) or (
        hi is not None and (x > hi or (m["hi_open"] and x == hi)))
    if bad:
        raise ConfigError(file, key, x, _range_text(m))
    return x


def _coerce(file: str, key: str, raw, tp, m):
    """Check one value against its annotated type and range; return the typed value.

    ``X | None``: TOML has no null, so a key that is present holds an X (absent: the default)."""
    origin = typing.get_origin(tp)
    if origin in (types.UnionType, typing.Union):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return _coerce(file, key, raw, args[0], m)
    if tp is float:
        return _check_num(file, key, raw, m)
    if tp is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(file, key, raw, "expected an integer")
        _check_num(file, key, raw, m)
        return int(raw)
    if tp is bool:
        if not isinstance(raw, bool):
            raise ConfigError(file, key, raw, "expected true or false")
        return raw
    if tp is str:
        if not isinstance(raw, str):
            raise ConfigError(file, key, raw, "expected a string")
        if m["choices"] is not None and raw not in _choices(m):
            raise ConfigError(file, key, raw, _range_text(m))
        return raw
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:  # variable length
            if not isinstance(raw, list):
                raise ConfigError(file, key, raw, "expected a list")
            return tuple(_coerce(file, f"{key}[{i}]", r, args[0], m) for i, r in enumerate(raw))
        if not isinstance(raw, list) or len(raw) != len(args):
            raise ConfigError(file, key, raw, f"expected a list of {len(args)} numbers")
        return tuple(_coerce(file, f"{key}[{i}]", r, a, m)
                     for i, (r, a) in enumerate(zip(raw, args)))
    if dataclasses.is_dataclass(tp):
        return _build(file, key, raw, tp)
    if tp is dict:
        if not isinstance(raw, dict):
            raise ConfigError(file, key, raw, "expected a table")
        return dict(raw)
    raise TypeError(f"unsupported config type {tp!r}")  # programming error, not user input


def _build(file: str, prefix: str, raw, cls):
    """Build dataclass ``cls`` from table ``raw``; reject unknown keys; run ``cls.validate``."""
    if not isinstance(raw, dict):
        raise ConfigError(file, prefix or "<root>", raw, "expected a table")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for k in raw:
        if k not in fields:
            raise ConfigError(file, f"{prefix}.{k}" if prefix else k, raw[k],
                              "unknown key; allowed keys: " + ", ".join(sorted(fields)))
    kw = {}
    for name, f in fields.items():
        key = f"{prefix}.{name}" if prefix else name
        if name in raw:
            kw[name] = _coerce(file, key, raw[name], hints[name], f.metadata or _NO_META)
        elif dataclasses.is_dataclass(hints[name]) and f.default is dataclasses.MISSING and \
                f.default_factory is dataclasses.MISSING:
            kw[name] = _build(file, key, {}, hints[name])
    obj = cls(**kw)
    if hasattr(obj, "validate"):
        obj.validate(file, prefix)
    if hasattr(obj, "check"):
        # a law's own settings (mavaug.laws.settings) check themselves without the file
        try:
            obj.check()
        except SettingsError as exc:
            raise ConfigError(file, _k(prefix, exc.key), exc.value, exc.allowed) from None
    return obj


_NO_META = {"lo": None, "hi": None, "lo_open": False, "hi_open": False, "choices": None, "doc": ""}


def _bounds(file, key, pair):
    lo, hi = pair
    if not lo < hi:
        raise ConfigError(file, key, list(pair), "lower bound must be below upper bound")


def _k(prefix, name):
    return f"{prefix}.{name}" if prefix else name


# --------------------------------------------------------------------------------------------
# Files


def _read_toml(path: Path) -> dict:
    """The TOML table of ``path``, within the limits (:data:`MAX_FILE_BYTES`,
    :data:`MAX_DEPTH`); every failure is a :class:`ConfigError`."""
    f = str(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
            if len(data) > MAX_FILE_BYTES:
                size = os.fstat(fh.fileno()).st_size
                raise ConfigError(f, "<file>", f"{max(size, len(data))} bytes",
                                  f"a config file may hold at most {MAX_FILE_BYTES} bytes (1 MiB)")
    except FileNotFoundError:
        raise ConfigError(f, "<file>", f, "file not found") from None
    except OSError as exc:
        raise ConfigError(f, "<file>", f, f"cannot read: {exc.strerror}") from None
    try:
        raw = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f, "<file>", f, f"not valid TOML: not UTF-8 at byte {exc.start}") \
            from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f, "<file>", f, f"not valid TOML: {exc}") from None
    except RecursionError:
        line, key = _deep_line(data.decode("utf-8"))
        raise ConfigError(f, key or "<file>", f"line {line}" if line else "?", _TOO_DEEP) \
            from None
    deep = _too_deep(raw)
    if deep is not None:
        raise ConfigError(f, deep[0], deep[1], _TOO_DEEP)
    return raw


_TOO_DEEP = (f"nested deeper than {MAX_DEPTH} levels; allowed: tables and arrays nested at most "
             f"{MAX_DEPTH} levels deep")


def _too_deep(raw: dict, bound: int = MAX_DEPTH):
    """(key path, value) of a table or array nested deeper than ``bound``, or None. Iterative:
    a file nested hundreds of levels deep costs no recursion."""
    stack = [(raw, "", 0)]
    while stack:
        node, path, depth = stack.pop()
        items = node.items() if isinstance(node, dict) else enumerate(node)
        for k, v in items:
            if isinstance(v, (dict, list)):
                p = f"{path}[{k}]" if isinstance(node, list) else (f"{path}.{k}" if path else k)
                if depth + 1 > bound:
                    return p, v
                stack.append((v, p, depth + 1))
    return None


def _deep_line(text: str, bound: int = MAX_DEPTH):
    """(line, top-level key) where ``[`` / ``{`` outside strings and comments first nest deeper
    than ``bound``: where to look in a file too deep for the TOML parser itself."""
    depth, line, key, start, i, n = 0, 1, None, 0, 0, len(text)
    while i < n:
        c = text[i]
        if c == "\n":
            line, start = line + 1, i + 1
        elif c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif c in "\"'":
            q = c * 3 if text.startswith(c * 3, i) else c
            j = i + len(q)
            while j < n and not text.startswith(q, j):
                j += 2 if (c == '"' and text[j] == "\\") else 1
            line += text.count("\n", i, j)
            i = j + len(q)
            continue
        elif c == "=" and depth == 0:
            key = text[start:i].strip() or None
        elif c in "[{":
            depth += 1
            if depth > bound:
                return line, key
        elif c in "]}":
            depth = max(0, depth - 1)
        i += 1
    return None, key


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def resolve(name_or_path: str | Path, base: Path | None = None) -> Path:
    """A config file by path, or by name in ``configs/`` (``paper-load`` ->
    configs/paper-load.toml).

    Parameters
    ----------
    name_or_path : str or Path
        A path, or a name in ``configs/`` with or without ``.toml``.
    base : Path, optional
        The directory of the file that names it (a scenario's): tried first for a relative path.

    Returns
    -------
    Path
        The first of ``base / name``, ``name``, ``configs/name`` and ``configs/name.toml`` that is
        a file.

    Raises
    ------
    ConfigError
        None of them is a file (the message lists the scenarios in ``configs/``).
    """
    p = Path(name_or_path)
    # a name given in a file is relative to that file first, then the working directory
    candidates = [base / p, p] if base is not None and not p.is_absolute() else [p]
    candidates += [CONFIG_DIR / p, CONFIG_DIR / f"{p}.toml"]
    for c in candidates:
        if c.is_file():
            return c
    raise ConfigError(str(p), "<file>", str(name_or_path),
                      "no such file; scenarios in configs/: " + ", ".join(scenario_names()))


def scenario_names(directory: Path | None = None) -> list[str]:
    """The scenarios in ``directory`` (default the bundled configs/): the names of its TOML files
    that hold a ``[scenario]`` table (vehicle and law files do not), sorted.

    Parameters
    ----------
    directory : Path, optional
        The folder searched.

    Returns
    -------
    list of str
        The names, without ``.toml``.
    """
    import tomllib
    out = []
    for q in sorted((directory or CONFIG_DIR).glob("*.toml")):
        try:
            if q.stat().st_size <= MAX_FILE_BYTES and isinstance(
                    tomllib.loads(q.read_text(encoding="utf-8")).get("scenario"), dict):
                out.append(q.stem)
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            continue
    return out


def _only(path, raw, *tables):
    for k in raw:
        if k not in tables:
            raise ConfigError(str(path), k, raw[k], "unknown table; allowed: " + ", ".join(tables))
