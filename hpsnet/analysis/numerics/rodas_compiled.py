"""The compiled RODAS4 path: a model's kernels and the step loop in machine code (numba).

What runs compiled
------------------
The fast path's ODE ``f = L·y + r(t, y_S)`` (:class:`~hpsnet.analysis.timedomain.problem.FastODE`)
with its two generated kernels -- ``r``, and the state-dependent Jacobian entries with ∂f/∂t (the
factories of :func:`hpsnet.assembly.codegen.generate_kernel`) -- under the integrator of
:mod:`hpsnet.analysis.numerics.rodas_nb`: RODAS4 as :func:`~hpsnet.analysis.numerics.rosenbrock.rodas4`
runs it, its step control and the band LU.  No Python runs per step: the loop returns to Python
only every 1/:data:`CHUNKS` of the run when there is output to stream or progress to show (and so
lets Ctrl-C in), when its segment store is full, or at the end.  The dense output and the output
columns are numpy's, on the same segments as the python kernel's.

How
---
:func:`emit_kernel` turns a generated factory's inner ``kernel(v)`` into ``name(v, c, tb, o0, ...)``
on pointers: the closure's values (the hoisted parameter expressions and the parameters) become
``c[i]`` -- read from the python kernel's closure at run time, so one compiled kernel serves every
parameter vector -- the outputs are written into ``o0, ...``, and the lookup tables' calls
(``_tables[key].ev(x, nu)``, ``ev2``, ``recip_integral``, ``recip_integral_inverse``) become calls of
:mod:`hpsnet.analysis.numerics.tables_nb` on one packed array (:func:`pack_tables`).
:func:`module_source` makes them numba ``cfunc`` s in a module that :func:`load` writes into hpsnet's
cache directory (:mod:`hpsnet.core.cache`), named by the hash of its text and hpsnet's code version,
and imports, compiled with ``cache=True``.  The loop is compiled once for every model (numba caches
it beside its source) and takes the kernels as first-class function arguments: a compiled function
that took another *jitted* function as an argument could not be cached, one that takes a cfunc's
function type can.  So the first run of a model compiles its kernels (seconds); later runs and every
study worker load machine code from the caches.

numba is optional (the ``compiled`` extra): :func:`available` says whether it can be imported.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import math
import os
import sys
import time as _time
from pathlib import Path

import numpy as np

from hpsnet.core.errors import ModelError
from .rosenbrock import SegmentStore, progress_reporter

#: the table methods generated code calls, and the evaluator of :mod:`.rodas_nb` for each
_TABLE_CALLS = {"ev": "tab_ev", "ev2": "tab_ev2", "recip_integral": "tab_recip", "recip_integral_inverse": "tab_recip_inv"}
#: simulated-time chunks of a run with a sink or progress (the loop returns to Python between them)
CHUNKS = 50
_LOADED: dict = {}


def available() -> bool:
    """Whether numba can be imported here (found without importing it: that takes ~0.5 s)."""
    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):       # pragma: no cover - a broken installation
        return False


def why_unavailable() -> str:
    """The one-line reason the compiled kernel cannot run here."""
    return "the compiled kernel needs numba, which is not installed: pip install 'hpsnet[compiled]'"


# =========================================================================== emitting
class _Kernel(ast.NodeTransformer):
    """Rewrites the body of a generated ``kernel(v)``: table calls to the evaluators of :mod:`.rodas_nb`."""

    def __init__(self, tables: list):
        self.tables = tables            # keys in the order of the packed array
        self.uses: dict = {}            # key -> set of methods

    def visit_Call(self, node):
        self.generic_visit(node)
        f = node.func
        if (isinstance(f, ast.Attribute) and isinstance(f.value, ast.Subscript) and isinstance(f.value.value, ast.Name)
                and f.value.value.id == "_tables" and isinstance(f.value.slice, ast.Constant)):
            key, meth = f.value.slice.value, f.attr
            if meth not in _TABLE_CALLS:
                raise ModelError(f"the compiled kernel cannot evaluate the table method {meth!r} ({key})")
            if key not in self.tables:
                self.tables.append(key)
            self.uses.setdefault(key, set()).add(meth)
            args = [ast.Name("tb", ast.Load()), ast.Constant(self.tables.index(key))] + node.args
            return ast.copy_location(ast.Call(ast.Name(_TABLE_CALLS[meth], ast.Load()), args, []), node)
        return node


def _inner(factory_source: str):
    """(the factory's AST, its inner ``kernel`` FunctionDef, the kernel's free variables in the
    order of its code object)."""
    tree = ast.parse(factory_source)
    fac = tree.body[0]
    inner = next(s for s in fac.body if isinstance(s, ast.FunctionDef) and s.name == "kernel")
    code = compile(factory_source, "<kernel>", "exec")
    fcode = next(c for c in code.co_consts if hasattr(c, "co_code"))
    kcode = next(c for c in fcode.co_consts if hasattr(c, "co_code") and c.co_name == "kernel")
    return inner, [nm for nm in kcode.co_freevars if nm != "_array"]


def _outputs(ret: ast.Return) -> list:
    """The lists of element expressions of the kernel's returned tuple of arrays."""
    outs = []
    for elt in ret.value.elts:
        if isinstance(elt, ast.Call) and isinstance(elt.func, ast.Name) and elt.func.id == "_array":
            outs.append(list(elt.args[0].elts))
        elif isinstance(elt, ast.Call) and isinstance(elt.func, ast.Attribute) and elt.func.attr == "zeros":
            outs.append([])
        else:
            raise ModelError(f"the compiled kernel cannot read this generated output: {ast.unparse(elt)[:60]}")
    return outs


def emit_kernel(name: str, factory_source: str, tables: list) -> tuple[str, list, dict]:
    """The source of ``name(v, c, tb, o0, ...)`` from a :func:`~hpsnet.assembly.codegen.generate_kernel`
    factory: ``v`` the variables, ``c`` the closure's values in the order of the returned names,
    ``tb`` the packed tables (their keys appended to ``tables``), outputs written into ``o0, ...``.
    Returns (source, the closure names, {table key: methods used})."""
    inner, free = _inner(factory_source)
    rewrite = _Kernel(tables)
    body = [rewrite.visit(s) for s in inner.body]
    ret = body.pop()
    lines = [f"def {name}(v, c, tb, {', '.join(f'o{i}' for i in range(len(ret.value.elts)))}):"]
    lines += [f"    {nm} = c[{i}]" for i, nm in enumerate(free)]
    for stmt in body:
        if isinstance(stmt, ast.Assign) and isinstance(stmt.targets[0], ast.Tuple):     # _v0, _v1, ... = v
            lines += [f"    {t.id} = v[{j}]" for j, t in enumerate(stmt.targets[0].elts)]
        else:
            lines.append("    " + ast.unparse(stmt))
    for oi, elts in enumerate(_outputs(ret)):
        lines += [f"    o{oi}[{j}] = {ast.unparse(e)}" for j, e in enumerate(elts)]
    return "\n".join(lines) + "\n", free, rewrite.uses


@functools.lru_cache(maxsize=16)
def module_source(f_source: str, j_source: str, *, cache: bool = True) -> tuple[str, dict]:
    """The generated module of one model: its kernels as numba ``cfunc`` s of pointers --
    ``kernel_f(v, c, tb, o0)`` (r) and ``kernel_j(v, c, tb, o0, o1)`` (the Jacobian's varying
    entries and ∂f/∂t) -- calling :mod:`.rodas_nb`'s table evaluators.  Returns (text, meta) with
    meta ``{"f_names", "j_names", "tables", "uses"}`` (kept per process: the caller must not change them)."""
    tables: list = []
    kf, f_names, uf = emit_kernel("kernel_f", f_source, tables)
    kj, j_names, uj = emit_kernel("kernel_j", j_source, tables)
    uses = {k: sorted(uf.get(k, set()) | uj.get(k, set())) for k in tables}
    opts = f"cache={bool(cache)!r}, error_model='numpy'"
    text = "\n".join([
        "# generated by hpsnet.analysis.numerics.rodas_compiled: one model's fast-path kernels as numba cfuncs",
        "# (do not edit: the file is named by its content's hash and hpsnet's code version)",
        "import math", "", "from numba import cfunc, types", "",
        "from hpsnet.analysis.numerics.tables_nb import tab_ev, tab_ev2, tab_recip, tab_recip_inv  # noqa: F401", "",
        "_P = types.CPointer(types.float64)", "", "",
        f"@cfunc(types.void(_P, _P, _P, _P), {opts})", kf, "",
        f"@cfunc(types.void(_P, _P, _P, _P, _P), {opts})", kj])
    return text, {"f_names": f_names, "j_names": j_names, "tables": tables, "uses": uses}


# =========================================================================== loading
def load(text: str):
    """The generated module of ``text``, compiled by numba (from its cache when warm): written once
    into hpsnet's cache directory under the hash of its text and hpsnet's code version (a private
    directory of this process when the cache is off or cannot be written), imported under a unique
    name, kept for the process."""
    from hpsnet.core import cache

    digest = hashlib.sha256(f"{cache.code_version()}\0{text}".encode()).hexdigest()[:24]
    mod = _LOADED.get(digest)
    if mod is not None:
        return mod
    name = f"hpsnet_nb_{digest}"
    path = cache.cache_dir() / "compiled" / f"{name}.py"
    if cache.enabled() and not path.exists():
        cache.put_bytes(path, text.encode("utf-8"))
    if not cache.enabled() or not path.exists():
        path = _private_dir() / f"{name}.py"
        path.write_text(text, encoding="utf-8")
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    _LOADED[digest] = mod
    return mod


def _private_dir() -> Path:
    """A directory of this process for generated modules, removed at its exit."""
    d = _LOADED.get("<dir>")
    if d is None:
        import atexit
        import shutil
        import tempfile

        d = _LOADED["<dir>"] = Path(tempfile.mkdtemp(prefix="hpsnet-nb-"))
        atexit.register(shutil.rmtree, d, True)
    return d


def pack_tables(tables: list, uses: dict) -> np.ndarray:
    """The lookup tables (``Table`` objects, in the order of the emitted keys) as one float64 array:
    ``tb[k]`` the offset of table k, then per table the header of :mod:`.rodas_nb` (``T_*``) and its
    data: 1-D the breakpoints and the coefficients of every derivative order (highest power first),
    with the reciprocal integral's Gauss-Legendre rule and sub-grid when the kernels call it; 2-D
    both axes and the Hermite patches A (2, 2, nx, ny)."""
    parts: list = [np.zeros(len(tables))]
    size = len(tables)
    for k, table in enumerate(tables):
        recip = bool({"recip_integral", "recip_integral_inverse"} & set(uses.get(table.key, ())))
        block = _pack_one(table, recip)
        parts[0][k] = size
        parts.append(block)
        size += block.size
    return np.ascontiguousarray(np.concatenate(parts), dtype=float)


def _pack_one(table, recip: bool) -> np.ndarray:
    from . import tables_nb as nb
    arr = table.arrays(recip=recip)
    head = np.zeros(nb.T_HEADER)
    head[nb.T_EXT] = {"hold": nb.EXT_HOLD, "linear": nb.EXT_LINEAR, "error": nb.EXT_ERROR}[table.extrapolation]
    head[nb.T_X] = nb.T_HEADER
    if table.ndim == 2:
        x, x2, A = arr["x"], arr["x2"], arr["A"]
        head[nb.T_KIND], head[nb.T_N1], head[nb.T_N2], head[nb.T_AUX] = 2, x.size, x2.size, float(arr["linear"])
        head[nb.T_C] = nb.T_HEADER + x.size + x2.size
        return np.concatenate([head, x, x2, np.ascontiguousarray(A, float).ravel()])
    x, coefs = arr["x"], arr["coefs"]
    head[nb.T_KIND], head[nb.T_N1], head[nb.T_N2] = 1, x.size - 1, coefs[0].shape[0]
    head[nb.T_C] = nb.T_HEADER + x.size
    data = [head, x] + [np.ascontiguousarray(c, float).ravel() for c in coefs]
    if recip:
        head[nb.T_R] = nb.T_HEADER + x.size + sum(c.size for c in coefs)
        t, w = arr["gl"]
        sseg = np.asarray(arr["sseg"], float)
        data += [np.array([t.size], float), t, w, np.array([sseg.size], float), np.asarray(arr["sx"], float), sseg,
                 np.asarray(arr["G"], float)]
    return np.concatenate(data)


# =========================================================================== running
class CompiledRodas:
    """RODAS4 on ``f = L·y + r(t, y_S)`` in compiled code (the ``ode`` of
    :class:`~hpsnet.analysis.timedomain.problem.FastODE`, in its state order).

    ``kernels``: (factory source of r, of the Jacobian entries, the python kernels built from them
    at this parameter vector -- their closures give the constants and their globals the tables);
    ``L`` the constant matrix, ``S`` the states the kernels read, ``rrows``/``ftrows`` the rows r and
    ∂f/∂t fill, ``jc`` the constant Jacobian entries at the flat band positions ``pos_c`` (with the
    varying ones at ``pos_v``), ``kl``/``ku`` the band.  ``load_s``: the time numba took to compile or
    load the loop; ``compiled``: whether it compiled (a cold cache)."""

    def __init__(self, kernels, L, S, rrows, ftrows, jc, pos_c, pos_v, kl, ku):
        from hpsnet.core import cache
        from .lapack import lapack

        t0 = _time.perf_counter()
        lapack()                            # numba imports scipy.linalg: first without the numpy modules it drags in
        from . import rodas_nb

        f_src, j_src, f_py, j_py = kernels
        text, meta = module_source(f_src, j_src, cache=cache.enabled())
        kmod = load(text)                   # the model's kernels (compiled, or loaded from numba's cache)
        self.nb = rodas_nb
        n = L.shape[0]
        self.n, self.kl, self.ku = n, int(kl), int(ku)
        tb = pack_tables(_tables_of(f_py, j_py, meta["tables"]), meta["uses"])
        Lc = np.asarray(L, float)
        nz = Lc != 0.0
        Lp = np.concatenate([[0], np.cumsum(nz.sum(axis=1))]).astype(np.int64)
        Li = np.nonzero(nz)[1].astype(np.int64)
        self.m = (Lp, Li, np.ascontiguousarray(Lc[nz]), np.asarray(S, np.int64), np.asarray(rrows, np.int64),
                  np.asarray(ftrows, np.int64), _closure(f_py, meta["f_names"]), _closure(j_py, meta["j_names"]), tb,
                  kmod.kernel_f, kmod.kernel_j)
        ld = 2 * self.kl + self.ku + 1
        tmpl = np.zeros(ld * n)
        tmpl[np.asarray(pos_c, np.int64)] = -np.asarray(jc, float)
        self.tmpl, self.pos_v = tmpl, np.asarray(pos_v, np.int64)
        self.nr, self.nj, self.nt, self.ns = len(rrows), self.pos_v.size, len(ftrows), len(S)
        self.cache_state = self._compile()
        self.load_s = _time.perf_counter() - t0

    def _compile(self) -> str:
        """numba compiles :func:`.rodas_nb.start` and :func:`.rodas_nb.advance` for this run's argument
        types, or loads them from its cache: ``"compiled"``, ``"hit"`` (from the cache) or ``"loaded"``
        (already in this process).  The loop is the same for every model (the kernels are arguments)."""
        from numba import typeof

        nb = self.nb
        s, V, w, (v, r, jv, ftv), store = self._work(np.zeros(self.n), np.ones(self.n), 1.0, 1e-6, math.inf, 0.0, 1)
        start = (s, V["y"], V["f0"], V["ft"], self.m, w, v, r, jv, ftv)
        advance = (1.0, s, V["y"], V["f0"], V["ft"], V["K"], V["ya"], V["yn"], V["absy"], V["absn"], V["atol"], self.m, w,
                   v, r, jv, ftv, store.T, store.H, store.Y, store.D)
        sig = tuple(typeof(a) for a in advance)
        if sig in nb.advance.overloads:
            return "loaded"
        misses = sum(nb.advance.stats.cache_misses.values())
        for fn, args in ((nb.start, start), (nb.advance, advance)):
            fn.compile(tuple(typeof(a) for a in args))
        return "compiled" if sum(nb.advance.stats.cache_misses.values()) > misses else "hit"

    def _work(self, y0, atol, t_end, rtol, max_step, t0, cap):
        """The state of a run: the scalars (:mod:`.rodas_nb`'s ``S_*``), the vectors, the band's work."""
        nb, n = self.nb, self.n
        s = np.zeros(nb.S_SIZE)
        hmax = min(max_step, t_end)
        s[nb.S_H] = s[nb.S_HACC] = min(1e-5, hmax)
        s[nb.S_ERRACC], s[nb.S_TEND], s[nb.S_HMAX], s[nb.S_RTOL], s[nb.S_T0] = 1.0, t_end, hmax, float(rtol), t0
        y = np.array(y0, float)
        vec = dict(y=y, f0=np.zeros(n), ft=np.zeros(n), K=np.zeros((7, n)), ya=np.zeros(n), yn=np.zeros(n),
                   absy=np.abs(y), absn=np.zeros(n), atol=np.ascontiguousarray(atol, float))
        ld = 2 * self.kl + self.ku + 1
        w = (np.zeros(ld * n), self.kl, self.ku, np.zeros(n, np.int64), self.tmpl, self.pos_v)
        scratch = (np.zeros(self.ns + 1), np.zeros(self.nr), np.zeros(self.nj), np.zeros(self.nt))
        return s, vec, w, scratch, SegmentStore(y, cap)

    def run(self, y0, t_end, rtol, atol, max_step, *, t0=0.0, progress=None, wall0=None, on_step=None):
        """As :func:`~hpsnet.analysis.numerics.rosenbrock.rodas4`: (steps, failure, t_last, y_last,
        segments) and the counts (nfev, njev); ``t0`` shifts the time the kernels see (an FMU's
        communication step starts there).  With ``on_step`` or ``progress`` the loop returns every
        1/:data:`CHUNKS` of [0, t_end] to call them."""
        nb = self.nb
        s, vec, w, (v, r, jv, ftv), store = self._work(y0, atol, t_end, rtol, max_step, t0, 256)
        V = vec
        nb.start(s, V["y"], V["f0"], V["ft"], self.m, w, v, r, jv, ftv)
        report = progress_reporter(progress, t_end, _time.perf_counter() if wall0 is None else wall0)
        chunk = t_end / CHUNKS if (on_step is not None or progress is not None) else math.inf
        code = nb.RUNNING
        while code in (nb.RUNNING, nb.FULL):
            if code == nb.FULL:
                store.grow()
            t_stop = min(s[nb.S_T] + chunk, t_end)
            code = nb.advance(t_stop, s, V["y"], V["f0"], V["ft"], V["K"], V["ya"], V["yn"], V["absy"], V["absn"],
                              V["atol"], self.m, w, v, r, jv, ftv, store.T, store.H, store.Y, store.D)
            store.k = int(s[nb.S_K])
            t, steps = float(s[nb.S_T]), int(s[nb.S_STEPS])
            if on_step is not None and store.k:
                on_step(t, store)
            report(t, steps)
        failure = None
        if code == nb.UNDERFLOW:
            failure = (t, f"step size underflow (h = {s[nb.S_H]:.3g} s)", V["y"].copy())
        elif code == nb.NONFINITE:
            failure = (t, "the right-hand side became non-finite", V["y"].copy())
        return (steps, failure, t, V["y"], store.segments()), (int(s[nb.S_NFEV]), int(s[nb.S_NJEV]))


def _closure(kernel, names) -> np.ndarray:
    """The values of a python kernel's closure variables ``names`` (floats), in that order."""
    cells = dict(zip(kernel.__code__.co_freevars, kernel.__closure__ or ()))
    return np.array([float(cells[nm].cell_contents) for nm in names], dtype=float)


def _tables_of(f_py, j_py, keys) -> list:
    """The Table objects of ``keys``, from the generated code's namespace (its ``_tables``)."""
    found = {}
    for fn in (f_py, j_py):
        found.update(fn.__globals__.get("_tables") or {})
    return [found[k] for k in keys]
