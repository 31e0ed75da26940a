"""The import graph of hpsnet: acyclic, no private names across modules, no dynamic imports.

Every module under ``hpsnet/`` is parsed with :mod:`ast` -- imports inside
functions included, since they are imports all the same -- and every import of
one of hpsnet's own modules becomes an edge ``importer -> imported`` (relative
imports resolved; ``from P import m`` is an edge to the submodule ``P.m`` when
``m`` is one, else to ``P``; a package's ``__init__`` counts as the package).

The rules:

1. the graph is acyclic;
2. no module imports another module's private names: ``from X import _name``,
   ``import hpsnet._mod`` or ``mod._name`` on a module bound by an import;
3. hpsnet's own modules are imported by plain import statements:
   no ``__import__`` (any argument whose value is not a literal naming another
   package), no ``importlib.import_module`` of a literal or
   literally-bound name of an hpsnet module, and no import of an hpsnet module
   inside a ``try`` whose handlers would catch an ImportError (an "optional"
   import hides a broken module behind a fallback).
"""
from __future__ import annotations

import ast
import itertools
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "hpsnet"
MAX_CYCLES = 500                     # simple cycles listed in a failure message


_IMPORT_ERRORS = {"ImportError", "ModuleNotFoundError", "Exception", "BaseException"}


# --------------------------------------------------------------------------- collecting
def package_modules(root: Path = ROOT, package: str = PACKAGE) -> dict[str, tuple[str, str, bool]]:
    """``{dotted name: (path relative to root, source, is_package)}`` for every module of ``package``."""
    out = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        is_pkg = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if is_pkg else parts)
        out[name] = (str(path.relative_to(root)), path.read_text(encoding="utf-8"), is_pkg)
    return out


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _catches_import_error(handler: ast.ExceptHandler) -> bool:
    if handler.type is None:
        return True
    kinds = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
    for k in kinds:
        name = k.id if isinstance(k, ast.Name) else k.attr if isinstance(k, ast.Attribute) else None
        if name in _IMPORT_ERRORS:
            return True
    return False


def _literal_strings(tree: ast.AST) -> dict[str, list[str]]:
    """Names bound to string literals anywhere in the module (``x = "a"``, ``for x in ("a", "b")``)."""
    out: dict[str, list[str]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    out.setdefault(t.id, []).append(node.value.value)
        elif isinstance(node, (ast.For, ast.comprehension)) and isinstance(node.target, ast.Name) \
                and isinstance(node.iter, (ast.Tuple, ast.List)):
            vals = [e.value for e in node.iter.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)]
            out.setdefault(node.target.id, []).extend(vals)
    return out


class _Scan(ast.NodeVisitor):
    """Imports of one module: edges, private names, dynamic and guarded imports."""

    def __init__(self, name: str, path: str, is_pkg: bool, modules, tree):
        self.name, self.path, self.is_pkg, self.modules = name, path, is_pkg, modules
        self.literals = _literal_strings(tree)
        self.edges: list[tuple[str, int]] = []
        self.private: list[str] = []
        self.dynamic: list[str] = []
        self.guarded: list[str] = []
        self.scopes: list[dict[str, str]] = [{}]     # names bound to hpsnet modules, per function
        self.guard = 0                                # inside a try that would catch an ImportError

    # -- helpers --------------------------------------------------------------
    def where(self, node) -> str:
        return f"{self.path}:{node.lineno}"

    def own(self, dotted: str) -> bool:
        return dotted == PACKAGE or dotted.startswith(PACKAGE + ".")

    def nearest(self, dotted: str) -> str | None:
        while dotted and dotted not in self.modules:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    def absolute(self, level: int, module: str | None) -> str:
        if level == 0:
            return module or ""
        base = self.name.split(".") if self.is_pkg else self.name.split(".")[:-1]
        base = base[:len(base) - (level - 1)]
        return ".".join(base + ([module] if module else []))

    def edge(self, target: str | None, node) -> None:
        if target is not None and target != self.name:
            self.edges.append((target, node.lineno))
        if self.guard:
            self.guarded.append(f"{self.where(node)}: {ast.unparse(node)}")

    def bind(self, local: str, module: str) -> None:
        self.scopes[-1][local] = module

    def bound(self, local: str) -> str | None:
        for scope in reversed(self.scopes):
            if local in scope:
                return scope[local]
        return None

    # -- scopes and guards ----------------------------------------------------
    def visit_FunctionDef(self, node):
        saved, self.guard = self.guard, 0
        self.scopes.append({})
        self.generic_visit(node)
        self.scopes.pop()
        self.guard = saved

    visit_AsyncFunctionDef = visit_FunctionDef
    visit_Lambda = visit_FunctionDef

    def visit_Try(self, node):
        catches = any(_catches_import_error(h) for h in node.handlers)
        self.guard += catches
        for stmt in node.body:
            self.visit(stmt)
        self.guard -= catches
        for stmt in itertools.chain(node.handlers, node.orelse, node.finalbody):
            self.visit(stmt)

    visit_TryStar = visit_Try

    # -- imports --------------------------------------------------------------
    def visit_Import(self, node):
        for alias in node.names:
            if not self.own(alias.name):
                continue
            self.edge(self.nearest(alias.name), node)
            if any(_is_private(p) for p in alias.name.split(".")):
                self.private.append(f"{self.where(node)}: import {alias.name}")
            if alias.asname:
                self.bind(alias.asname, alias.name)

    def visit_ImportFrom(self, node):
        base = self.absolute(node.level, node.module)
        if not self.own(base):
            return
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            if sub in self.modules:
                self.edge(sub, node)
                self.bind(alias.asname or alias.name, sub)
                if _is_private(alias.name):
                    self.private.append(f"{self.where(node)}: from {base} import {alias.name} (private module)")
                continue
            target = self.nearest(base)
            self.edge(target, node)
            if _is_private(alias.name) and target != self.name:
                self.private.append(f"{self.where(node)}: from {base} import {alias.name}")

    def visit_Attribute(self, node):
        if isinstance(node.value, ast.Name) and _is_private(node.attr):
            module = self.bound(node.value.id)
            if module is not None and module != self.name:
                self.private.append(f"{self.where(node)}: {node.value.id}.{node.attr} ({module}.{node.attr})")
        self.generic_visit(node)

    # -- dynamic imports ------------------------------------------------------
    def strings(self, arg) -> list[str] | None:
        """Possible values of an import_module/__import__ argument (None: unknown)."""
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            return [arg.value]
        if isinstance(arg, ast.JoinedStr) and arg.values and isinstance(arg.values[0], ast.Constant):
            return [str(arg.values[0].value)]
        if isinstance(arg, ast.Name) and arg.id in self.literals:
            return self.literals[arg.id]
        return None

    def visit_Call(self, node):
        f = node.func
        fname = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
        if fname in ("__import__", "import_module") and node.args:
            values = self.strings(node.args[0])
            own = values is not None and any(self.own(v) or v.startswith(".") for v in values)
            if own or (fname == "__import__" and values is None):
                self.dynamic.append(f"{self.where(node)}: {ast.unparse(node)}")
        self.generic_visit(node)


def scan(modules: dict[str, tuple[str, str, bool]]):
    """Import graph (edges carry ``where``) and the rule-2/rule-3 findings of ``modules``."""
    graph = nx.DiGraph()
    private, dynamic, guarded = [], [], []
    for name, (path, source, is_pkg) in modules.items():
        graph.add_node(name)
        tree = ast.parse(source, filename=path)
        s = _Scan(name, path, is_pkg, modules, tree)
        s.visit(tree)
        for target, line in s.edges:
            if not graph.has_edge(name, target):
                graph.add_edge(name, target, where=f"{path}:{line}")
        private += s.private
        dynamic += s.dynamic
        guarded += s.guarded
    return graph, private, dynamic, guarded


def cycles(graph: nx.DiGraph) -> tuple[list[str], bool]:
    """Readable simple cycles (each edge with the line that makes it); True if truncated."""
    found = list(itertools.islice(nx.simple_cycles(graph), MAX_CYCLES + 1))
    out = []
    for cyc in sorted(found[:MAX_CYCLES], key=lambda c: (len(c), c)):
        steps = [f"{a} -> {b} ({graph.edges[a, b]['where']})" for a, b in zip(cyc, cyc[1:] + cyc[:1])]
        out.append("; ".join(steps))
    return out, len(found) > MAX_CYCLES


@pytest.fixture(scope="module")
def hpsnet_scan():
    return scan(package_modules())


# --------------------------------------------------------------------------- the rules
def test_import_graph_is_acyclic(hpsnet_scan):
    graph = hpsnet_scan[0]
    found, truncated = cycles(graph)
    sccs = sorted((sorted(c) for c in nx.strongly_connected_components(graph) if len(c) > 1), key=len, reverse=True)
    assert not found, (
        f"{len(found)}{'+' if truncated else ''} import cycle(s) in hpsnet; strongly connected groups:\n"
        + "\n".join("  {" + ", ".join(c) + "}" for c in sccs)
        + "\ncycles:\n" + "\n".join(f"  {c}" for c in found))


def test_no_private_names_across_modules(hpsnet_scan):
    private = hpsnet_scan[1]
    assert not private, f"{len(private)} import(s) of another module's private names:\n" + "\n".join(
        f"  {p}" for p in private)


def test_own_modules_imported_plainly(hpsnet_scan):
    dynamic, guarded = hpsnet_scan[2], hpsnet_scan[3]
    assert not dynamic and not guarded, (
        f"dynamic imports of hpsnet modules ({len(dynamic)}):\n" + "\n".join(f"  {d}" for d in dynamic)
        + f"\nimports of hpsnet modules guarded by try/except ImportError ({len(guarded)}):\n"
        + "\n".join(f"  {g}" for g in guarded))


#: the layer folders of hpsnet, lowest first; a module may import from its own layer and the ones below
LAYERS = ("core", "model", "assembly", "analysis", "outputs", "cli")
#: modules above every layer: the package itself (the public API) and ``python -m hpsnet``
FACADE = ("hpsnet", "hpsnet.__main__")


def layer_of(module: str) -> int:
    """The rank of a module's layer (its first folder under hpsnet/); the facade is above them all."""
    if module in FACADE:
        return len(LAYERS)
    return LAYERS.index(module.split(".")[1])


def layer_name(module: str) -> str:
    return "facade" if module in FACADE else LAYERS[layer_of(module)]


def upward_imports(graph: nx.DiGraph) -> list[str]:
    """Every edge from a module to one in a higher layer (the facade included), with the line that makes it."""
    return sorted(f"{a} ({layer_name(a)}) -> {b} ({layer_name(b)}): {graph.edges[a, b]['where']}"
                  for a, b in graph.edges if layer_of(a) < layer_of(b))


def test_every_module_is_in_a_layer_folder(hpsnet_scan):
    graph = hpsnet_scan[0]
    stray = sorted(m for m in graph.nodes if m not in FACADE and m.split(".")[1] not in LAYERS)
    assert not stray, f"modules outside the layer folders {LAYERS}: {stray}"


def test_no_module_imports_from_a_higher_layer(hpsnet_scan):
    up = upward_imports(hpsnet_scan[0])
    assert not up, f"{len(up)} import(s) from a lower layer to a higher one:\n" + "\n".join(f"  {u}" for u in up)


def test_layer_check_sees_an_upward_import():
    graph, *_ = _fake({"hpsnet.__init__": "from .cli import app\n",
                       "hpsnet.cli.__init__": "", "hpsnet.cli.app": "from ..core import errors\n",
                       "hpsnet.core.__init__": "", "hpsnet.core.errors": "from ..model import m\n",
                       "hpsnet.model.__init__": "", "hpsnet.model.m": "import hpsnet\n"})
    assert upward_imports(graph) == [
        "hpsnet.core.errors (core) -> hpsnet.model.m (model): hpsnet/core/errors.py:1",
        "hpsnet.model.m (model) -> hpsnet (facade): hpsnet/model/m.py:1"]


# --------------------------------------------------------------------------- the checker itself
def test_scan_sees_the_package(hpsnet_scan):
    """The graph is not vacuous: top-level, function-level and relative imports are all edges."""
    graph = hpsnet_scan[0]
    for a, b in [("hpsnet.cli.app", "hpsnet.cli.freq"),                           # top level
                 ("hpsnet.cli.app", "hpsnet.analysis.modal"),                     # inside a command function
                 ("hpsnet.analysis.study.analyses", "hpsnet.analysis.roots"),     # a package: its __init__
                 ("hpsnet.analysis.roots", "hpsnet.analysis.roots.search"),       # from a package's __init__
                 ("hpsnet.analysis.roots.search", "hpsnet.analysis.roots.polish"),
                 ("hpsnet.model.scenario", "hpsnet.core.errors")]:  # across layers
        assert graph.has_edge(a, b), (a, b)


def _fake(files: dict[str, str]):
    mods = {}
    for name, src in files.items():
        is_pkg = name.endswith(".__init__")
        dotted = name[:-len(".__init__")] if is_pkg else name
        mods[dotted] = (name.replace(".", "/") + ".py", src, is_pkg)
    return scan(mods)


def test_scan_rules_on_a_toy_package():
    graph, private, dynamic, guarded = _fake({
        "hpsnet.__init__": "from .errors import Error\n",
        "hpsnet.errors": "class Error(Exception):\n    _code = 1\n",
        "hpsnet.a": ("from . import b\n"
                     "def f():\n"
                     "    from .b import _helper, g\n"
                     "    return b._secret, g\n"),
        "hpsnet.b": ("import importlib\n"
                     "def g():\n"
                     "    from hpsnet import a\n"
                     "    try:\n"
                     "        from .errors import Error\n"
                     "    except ImportError:\n"
                     "        Error = ValueError\n"
                     "    try:\n"
                     "        from .errors import Error as E2\n"         # not guarded: ValueError only
                     "    except ValueError:\n"
                     "        pass\n"
                     "    for m in ('hpsnet.a', 'hpsnet.errors'):\n"
                     "        __import__(m, fromlist=['x'])\n"
                     "    importlib.import_module('components.rotational')\n"   # another package: fine
                     "    return importlib.import_module('hpsnet.a')\n"),
        "hpsnet.sub.__init__": "from ..errors import Error\nfrom .c import h\n",
        "hpsnet.sub.c": "def h():\n    from .. import errors\n    return errors.Error._code\n",
    })
    assert set(graph.edges) == {("hpsnet", "hpsnet.errors"), ("hpsnet.a", "hpsnet.b"), ("hpsnet.b", "hpsnet.a"),
                                ("hpsnet.b", "hpsnet.errors"), ("hpsnet.sub", "hpsnet.errors"),
                                ("hpsnet.sub", "hpsnet.sub.c"), ("hpsnet.sub.c", "hpsnet.errors")}
    found, truncated = cycles(graph)
    assert len(found) == 1 and not truncated and "hpsnet.a -> hpsnet.b (hpsnet/a.py:1)" in found[0]
    assert private == ["hpsnet/a.py:3: from hpsnet.b import _helper", "hpsnet/a.py:4: b._secret (hpsnet.b._secret)"]
    assert [d.split(":")[1] for d in dynamic] == ["13", "15"]
    assert guarded == ["hpsnet/b.py:5: from .errors import Error"]
