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
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from dataclasses import field
from importlib import resources
from pathlib import Path


def config_dir() -> Path:
    """The bundled ``configs/`` directory, as a real directory on disk.

    The repository's top-level ``configs/`` is installed as the package ``mavaug.configs``
    (pyproject.toml), so it is found through :mod:`importlib.resources` in a wheel, an sdist
    install and an editable install alike. Imported from a checkout that was never installed
    (``python -m mavaug.cli`` in the repository), the sibling ``configs/`` is used. Should the
    resources not be plain files (a zip import), they are copied once into a temporary
    directory, because scenario files name their vehicle and laws by relative path.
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


class ConfigError(ValueError):
    """A configuration file, key or value is not allowed."""

    def __init__(self, file: str, key: str, value: object, allowed: str):
        self.file, self.key, self.value, self.allowed = file, key, value, allowed
        super().__init__(f"{file}: key '{key}' = {value!r}: {allowed}")


# --------------------------------------------------------------------------------------------
# Field helpers: range metadata lives on the field so the loader can check it generically.


def _f(default, lo=None, hi=None, lo_open=False, hi_open=False, choices=None, doc=""):
    """A dataclass field with its default and what is allowed: a number range [lo, hi] (open
    ends with ``lo_open`` / ``hi_open``), or ``choices`` (a tuple, or a function returning one
    when a file is loaded)."""
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "choices": choices,
            "doc": doc}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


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
    """Check one value against its annotated type and range; return the typed value."""
    origin = typing.get_origin(tp)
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
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(str(path), "<file>", str(path), "file not found") from None
    except OSError as exc:
        raise ConfigError(str(path), "<file>", str(path), f"cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), "<file>", str(path), f"not valid TOML: {exc}") from None


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def resolve(name_or_path: str | Path, base: Path | None = None) -> Path:
    """A config file by path, or by name in ``configs/`` (``paper-load`` ->
    configs/paper-load.toml)."""
    p = Path(name_or_path)
    # a name given in a file is relative to that file first, then the working directory
    candidates = [base / p, p] if base is not None and not p.is_absolute() else [p]
    candidates += [CONFIG_DIR / p, CONFIG_DIR / f"{p}.toml"]
    for c in candidates:
        if c.is_file():
            return c
    known = sorted(q.stem for q in CONFIG_DIR.glob("*.toml"))
    raise ConfigError(str(p), "<file>", str(name_or_path),
                      "no such file; scenarios in configs/: " + ", ".join(known))


def _only(path, raw, *tables):
    for k in raw:
        if k not in tables:
            raise ConfigError(str(path), k, raw[k], "unknown table; allowed: " + ", ".join(tables))
