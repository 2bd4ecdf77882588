"""Every public function or method that README.md or docs/ names has a numpydoc docstring.

docs/DESIGN.md §7 says public functions have numpydoc docstrings; this holds it for the ones
the documents point a reader to. A name is a backticked span of README.md or ``docs/*.md``,
read up to its first ``(``: a dotted path (``mavaug.config.law_for``, ``certificate.certify``,
``Augmenter.step``) resolves to the public functions whose module-qualified name, or a name a
module exports them under, ends with it at a dot; a bare name (``study_scenario``) resolves to
the public functions and methods of that name. A name that resolves to exactly one function
counts; so does an ambiguous one after a module path on the same line narrows it
(``mavaug/analysis/tune.py``'s ``tune``). Names that resolve to nothing (classes, options,
config keys) or to several functions are skipped, and a floor on the count checked keeps the
test from passing on an empty set.

The check uses numpydoc's own parser (``numpydoc.docscrape``): a summary line first; a
function with parameters has a ``Parameters`` section naming each (``self``/``cls`` excepted,
``*args``/``**kwargs`` by name); a function that returns a value (a return annotation other
than ``None``, or a ``return`` with a value in its body) has ``Returns`` (``Yields`` for a
generator). The number of all public functions with numpydoc sections is printed, not asserted.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import textwrap
import warnings
from pathlib import Path

import pytest

docscrape = pytest.importorskip("numpydoc.docscrape")

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[2]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
PACKAGES = ("mavaug", "sitl_plant")
SPAN = re.compile(r"`([^`\n]+)`")
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*")
PATH = re.compile(r"^((?:mavaug|sitl_plant)(?:/[A-Za-z0-9_]+)*)\.py$")
#: at least this many named functions are checked (50 when this was written; the test prints it)
FLOOR = 40
SECTIONS = ("Parameters", "Returns", "Yields", "Raises", "Attributes", "Other Parameters",
            "Receives", "Warns", "See Also", "Notes", "References", "Examples")


def _modules():
    """Every module of the packages, imported (``__main__`` modules are not: they run).

    A module that needs an optional package that is not installed (numba for a compiled law
    step) is left out; any other import error fails the test.
    """
    mods = []
    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        mods.append(pkg)
        for info in pkgutil.walk_packages(pkg.__path__, pkg_name + "."):
            if info.name.rsplit(".", 1)[-1] == "__main__":
                continue
            try:
                mods.append(importlib.import_module(info.name))
            except ModuleNotFoundError as exc:
                if (exc.name or "").split(".")[0] in PACKAGES:
                    raise
    return mods


def _ours(obj) -> bool:
    return getattr(obj, "__module__", "").split(".")[0] in PACKAGES


def _public(name: str) -> bool:
    return not name.startswith("_")


def _index(mods):
    """(functions, aliases): qualified name -> function, and every dotted name it is known by.

    A function is a public module-level function, or a public plain, static or class method of
    a public class, defined in the packages. Aliases are ``module.name`` for each module that
    binds it (re-exports included) and ``module.Class.method`` for methods.
    """
    funcs, aliases = {}, {}

    def add(func, alias):
        qual = f"{func.__module__}.{func.__qualname__}"
        funcs[qual] = func
        aliases.setdefault(qual, set()).add(alias)

    for mod in mods:
        for name, obj in vars(mod).items():
            if not _public(name) or not _ours(obj):
                continue
            if inspect.isfunction(obj) and _public(obj.__name__):
                add(obj, f"{mod.__name__}.{name}")
            elif inspect.isclass(obj) and _public(obj.__name__):
                for meth_name, raw in vars(obj).items():
                    meth = raw.__func__ if isinstance(raw, (staticmethod, classmethod)) else raw
                    if _public(meth_name) and inspect.isfunction(meth) and _ours(meth):
                        add(meth, f"{mod.__name__}.{name}.{meth_name}")
    return funcs, aliases


def _matches(token: str, aliases) -> set[str]:
    """Qualified names of the functions a dotted or bare token names."""
    out = set()
    for qual, names in aliases.items():
        if any(n == token or n.endswith("." + token) for n in names | {qual}):
            out.add(qual)
    return out


def _named(funcs, aliases) -> set[str]:
    """The functions README.md and docs/ name unambiguously (qualified names)."""
    named = set()
    for doc in DOCS:
        for line in doc.read_text(encoding="utf-8").splitlines():
            module = None
            for span in SPAN.findall(line):
                span = span.strip()
                path = PATH.match(span)
                if path:
                    module = path.group(1).replace("/", ".")
                    continue
                name = NAME.match(span.split("(", 1)[0].strip())
                if name is None or name.group(0) != span.split("(", 1)[0].strip():
                    continue
                hits = _matches(name.group(0), aliases)
                if len(hits) > 1 and module is not None:
                    hits = {q for q in hits if q.startswith(module + ".")
                            or any(a.startswith(module + ".") for a in aliases[q])}
                if len(hits) == 1:
                    named |= hits
    return named


def _returns_value(func) -> bool:
    """True if the function returns a value: a non-None return annotation, or a valued return."""
    ann = inspect.signature(func).return_annotation
    if ann is not inspect.Signature.empty:
        return ann not in (None, "None", type(None))
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    except (OSError, TypeError, SyntaxError):
        return False
    body = tree.body[0]
    stack = list(ast.iter_child_nodes(body))
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(node, ast.Return) and node.value is not None:
            if not (isinstance(node.value, ast.Constant) and node.value.value is None):
                return True
        stack.extend(ast.iter_child_nodes(node))
    return False


def _parse(func):
    """numpydoc's parse of the docstring, or None without one."""
    text = inspect.getdoc(func)
    if not text:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return docscrape.NumpyDocString(text)
        except Exception:  # numpydoc raises ValueError and others on malformed sections
            return None


def problems(func) -> list[str]:
    """What the docstring of ``func`` lacks: empty when it is a full numpydoc docstring."""
    doc = _parse(func)
    if doc is None:
        return ["no docstring (or one numpydoc cannot parse)"]
    out = []
    if not doc["Summary"]:
        out.append("no summary line")
    documented = set()
    for param in doc["Parameters"] + doc["Other Parameters"]:
        documented |= {p.strip().lstrip("*") for p in param.name.split(",")}
    wanted = [p for p in inspect.signature(func).parameters if p not in ("self", "cls")]
    missing = [p for p in wanted if p not in documented]
    if missing:
        out.append("Parameters lacks " + ", ".join(missing))
    generator = inspect.isgeneratorfunction(func)
    if generator and not doc["Yields"]:
        out.append("no Yields section")
    elif not generator and _returns_value(func) and not doc["Returns"]:
        out.append("no Returns section")
    return out


def _has_sections(func) -> bool:
    doc = _parse(func)
    return doc is not None and any(doc[s] for s in SECTIONS)


@pytest.fixture(scope="module")
def collected():
    funcs, aliases = _index(_modules())
    return funcs, _named(funcs, aliases)


def test_public_functions_docs_name_have_numpydoc_sections(collected):
    funcs, named = collected
    with_sections = sum(_has_sections(f) for f in funcs.values())
    print(f"numpydoc sections on {with_sections} of {len(funcs)} public functions; "
          f"{len(named)} named in README.md and docs/ checked")
    bad = {q: problems(funcs[q]) for q in sorted(named)}
    bad = {q: p for q, p in bad.items() if p}
    assert len(named) >= FLOOR, f"only {len(named)} named functions resolved (floor {FLOOR})"
    assert not bad, f"{len(bad)} of {len(named)} named functions lack numpydoc sections:\n  " + \
        "\n  ".join(f"{q}: {'; '.join(p)}" for q, p in bad.items())
