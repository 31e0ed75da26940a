"""``hpsnet report MODEL [--scenario S ...] --out report.html``: one self-contained HTML page.

The page holds, for any model (the sections never name a component):

1. the model summary -- components (name, type), mechanical DOFs, hydraulic nodes, and every
   parameter (model ``[parameters]``, component values, ``[fluid]``) with its value as written,
   its value in the parameter's unit and the provenance comments of the model file (the TOML
   comments next to each entry, read with tomlkit, :mod:`hpsnet.outputs.provenance`; a ``[model] extends``
   chain is followed);
2. the modal table and the mode-shape plots of the mechanical subsystem (:mod:`hpsnet.analysis.modal`);
3. the certified roots of ``det T(λ)`` in a rectangle with the ``log10 |det T|`` map, for a model
   with hydraulics (a purely mechanical model gets a note: its roots are the modes of section 2);
4. the time plots of the chosen scenarios (:mod:`hpsnet.analysis.timedomain`, :mod:`hpsnet.outputs.plots_time`);
5. one frequency response (:mod:`hpsnet.analysis.frf`) from a source's value to a signal.

Plots are PNG images embedded as ``data:`` URIs; the page loads nothing else (no external URL,
no script).  Every text that comes from the model file is HTML-escaped.  A section whose analysis
fails says so in the page (the message of the failure) and the report is still written.
"""
from __future__ import annotations

import base64
import datetime
import html
import io
import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hpsnet.core.errors import ModelError

from .provenance import provenance

TWO_PI = 2.0 * np.pi

#: the default rectangle of the root search (as ``hpsnet sweep``'s): Re [-200, 1] x Im [1, 3500]
DEFAULT_RE = (-200.0, 1.0)
DEFAULT_IM = (1.0, 3500.0)
#: points of the |det| map (Re x Im)
MAP_GRID = (120, 300)
#: points of the default frequency grid of the FRF
FRF_POINTS = 300


def esc(text) -> str:
    """``text`` HTML-escaped (quotes too: safe in attributes)."""
    return html.escape(str(text), quote=True)


def fmt(v) -> str:
    """A number for a table cell (6 significant digits, exponent outside [1e-3, 1e6))."""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if v == 0:
            return "0"
        if not math.isfinite(v):
            return str(v)
        return f"{v:.6g}" if 1e-3 <= abs(v) < 1e6 else f"{v:.4e}"
    return str(v)


# =========================================================================== page model
@dataclass
class Section:
    key: str
    title: str
    body: list[str] = field(default_factory=list)
    status: str = "ok"                  # ok | skipped | failed
    note: str = ""

    def add(self, fragment: str) -> None:
        self.body.append(fragment)

    def skip(self, note: str) -> None:
        self.status, self.note = "skipped", note
        self.add(f'<p class="note">{esc(note)}</p>')

    def fail(self, note: str) -> None:
        self.status, self.note = "failed", note
        self.add(f'<p class="note failed">Not available: {esc(note)}</p>')


def table_html(headers, rows, *, cls: str = "") -> str:
    """A table; ``headers`` and cells are escaped (numbers formatted by :func:`fmt`, right-aligned).
    A row that is a ``str`` is a group heading spanning every column."""
    out = [f'<table class="{esc(cls)}">' if cls else "<table>", "<thead><tr>"]
    out += [f"<th>{esc(h)}</th>" for h in headers]
    out.append("</tr></thead><tbody>")
    for r in rows:
        if isinstance(r, str):
            out.append(f'<tr class="group"><td colspan="{len(headers)}">{esc(r)}</td></tr>')
            continue
        out.append("<tr>")
        for c in r:
            num = isinstance(c, (int, float, np.integer, np.floating)) and not isinstance(c, bool)
            out.append(f'<td class="num">{esc(fmt(c))}</td>' if num else f"<td>{esc(fmt(c))}</td>")
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def img_html(png: bytes, alt: str) -> str:
    """An ``<img>`` holding ``png`` as a base64 ``data:`` URI."""
    data = base64.b64encode(png).decode("ascii")
    return f'<figure><img src="data:image/png;base64,{data}" alt="{esc(alt)}"><figcaption>{esc(alt)}</figcaption></figure>'


def plot_text(text: str) -> str:
    """``text`` for a matplotlib title: a ``$`` of a model's name is a dollar sign, not mathtext."""
    return str(text).replace("$", r"\$")


def _fig_png(fig) -> bytes:
    from .plots import pyplot

    plt = pyplot()
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    finally:
        plt.close(fig)
    return buf.getvalue()


def _drawn_png(draw) -> bytes:
    """The PNG a plotting function that writes a file (``draw(path)``) produces."""
    with tempfile.TemporaryDirectory(prefix="hpsnet-report-") as d:
        path = str(Path(d) / "plot.png")
        draw(path)
        return Path(path).read_bytes()


CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;margin:2em auto;max-width:72em;
color:#222;line-height:1.4;padding:0 1em}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.25em;border-bottom:2px solid #3465a4;padding-bottom:.2em;margin-top:2em}
h3{font-size:1.05em;margin-top:1.4em}
table{border-collapse:collapse;margin:.6em 0;font-size:.88em}th,td{border:1px solid #ccc;padding:.2em .5em;vertical-align:top}
th{background:#eef2f8;text-align:left}td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
tr.group td{background:#f6f6f6;font-style:italic}
table.params td:nth-child(2){white-space:nowrap}
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #ddd}figcaption{font-size:.85em;color:#555}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:.4em .8em}.failed{border-left-color:#c00;background:#fdecea}
.meta{color:#555;font-size:.9em}pre{white-space:pre-wrap;font-size:.85em;background:#f6f6f6;padding:.5em}
nav ul{columns:2}code{font-size:.92em}
"""


def page_html(title: str, meta: list[str], sections: list[Section]) -> str:
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{esc(title)}</title><style>{CSS}</style></head><body>",
           f"<h1>{esc(title)}</h1>"]
    out += [f'<p class="meta">{m}</p>' for m in meta]
    out.append("<nav><ul>" + "".join(f'<li><a href="#{esc(s.key)}">{esc(s.title)}</a>'
                                     + ("" if s.status == "ok" else f" ({esc(s.status)})") + "</li>"
                                     for s in sections) + "</ul></nav>")
    for s in sections:
        out.append(f'<section id="{esc(s.key)}"><h2>{esc(s.title)}</h2>')
        out += s.body
        out.append("</section>")
    out.append("</body></html>\n")
    return "\n".join(out)


# =========================================================================== sections
def summary_section(model, mech, prov) -> Section:
    sec = Section("summary", "Model summary")
    mech_nodes = [n for n in model.nodes if model.node_kind[n].mechanical]
    hyd = [n for n in model.nodes if not model.node_kind[n].mechanical]
    items = [f"<b>{len(model.components)}</b> components",
             f"<b>{len(mech.dofs) if mech is not None else 0}</b> mechanical DOFs",
             f"<b>{len(hyd)}</b> hydraulic nodes", f"<b>{len(model.symbols)}</b> parameters"]
    sec.add("<p>" + ", ".join(items) + ".</p>")
    sec.add("<h3>Components</h3>")
    rows = [[name, comp.type_name(), prov["components"].get(name, "")] for name, comp in model.components.items()]
    sec.add(table_html(["component", "type", "comment in the model file"], rows))
    if mech is not None:
        sec.add("<h3>Mechanical degrees of freedom</h3>")
        sec.add("<p>" + ", ".join(f"<code>{esc(d)}</code>" for d in mech.dofs) + "</p>")
        if mech.condensed:
            sec.add("<p>Condensed massless nodes: " + ", ".join(f"<code>{esc(d)}</code>" for d in mech.condensed) + "</p>")
    elif mech_nodes:
        sec.add(f"<p>{len(mech_nodes)} mechanical nodes.</p>")
    if hyd:
        sec.add("<h3>Hydraulic nodes</h3><p>" + ", ".join(f"<code>{esc(n)}</code>" for n in hyd) + "</p>")
    sec.add("<h3>Parameters</h3>")
    sec.add("<p>Every parameter of the model: the value as written in the model file, the value in the "
            "parameter's unit, and the provenance comments of the file.</p>")
    if prov["intro"]:
        sec.add("<pre>" + esc("\n".join(prov["intro"])) + "</pre>")
    rows = []
    syms = prov["symbols"]
    order = [s for s in prov["order"] if s in model.symbols] + [s for s in model.symbols if s not in syms]
    for s in order:
        info = syms.get(s, {})
        if info.get("heading"):
            rows.append(" ".join(info["heading"]))
        comment = info.get("comment", "")
        if info.get("note"):
            comment = (comment + " -- " if comment else "") + " ".join(info["note"])
        rows.append([s, info.get("text", "(default)"), float(model.symbols[s]), model.symbol_units.get(s, ""), comment])
    sec.add(table_html(["parameter", "as written", "value", "unit", "provenance"], rows, cls="params"))
    if model.tables:
        sec.add(tables_html(model.tables))
    return sec


def tables_html(tables) -> str:
    """The model's lookup tables: axes (points, range, SI unit), values, interpolation and
    extrapolation, and a plot of each 1-D table (a 2-D table as one curve per x2 knot)."""
    from .plots import pyplot

    rows = []
    for key, tab in tables.items():
        axes = "; ".join(f"{len(a)} points in [{a[0]:.6g}, {a[-1]:.6g}] {u}".rstrip()
                         for a, u in zip(tab.axes, tab.axis_units))
        vals = f"[{float(tab.values.min()):.6g}, {float(tab.values.max()):.6g}] {tab.unit}".rstrip()
        rows.append([key, f"{tab.ndim}-D", axes, vals, f"{tab.interpolation} / {tab.extrapolation}"])
    out = ["<h3>Lookup tables</h3>",
           table_html(["parameter", "kind", "axes (SI)", "values (SI)", "interpolation / extrapolation"], rows)]
    plt = pyplot()
    n = len(tables)
    fig, axs = plt.subplots(1, n, figsize=(4.2 * n, 3.0), squeeze=False)
    for ax, (key, tab) in zip(axs[0], tables.items()):
        x = tab.axes[0]
        xs = np.linspace(x[0], x[-1], 200)
        if tab.ndim == 1:
            ax.plot(xs, tab.ev(xs))
            ax.plot(x, tab.values, "o", ms=3)
        else:
            for x2 in tab.axes[1][:: max(1, len(tab.axes[1]) // 6)]:
                ax.plot(xs, tab.ev2(xs, np.full_like(xs, x2), 0, 0), lw=1, label=f"{x2:.4g}")
            ax.legend(fontsize=6, title=tab.axis_units[1] or None, title_fontsize=6)
        ax.set_title(key, fontsize=8)
        ax.set_xlabel(tab.axis_units[0] or "x", fontsize=8)
        ax.set_ylabel(tab.unit, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out.append(img_html(_fig_png(fig), "the lookup tables"))
    return "".join(out)


def modal_section(mech, progress=None):
    """The modal table and the mode-shape plot; returns (section, modes or None)."""
    sec = Section("modal", "Modal analysis (mechanical subsystem)")
    if mech is None:
        sec.skip("The model has no mechanical degrees of freedom: no modal analysis.")
        return sec, None
    from hpsnet.analysis.modal import analyse
    from .plots import mode_shapes

    if progress:
        progress("report: modal analysis")
    M, C, K = mech.matrices()
    modes = analyse(M, C, K, mech.dofs)
    rows = []
    for k, m in enumerate(modes.as_json()["modes"]):
        top = sorted(m["energy"].items(), key=lambda kv: -kv[1])[:2]
        rows.append([k + 1, m["frequency_hz"], m["damped_frequency_hz"], m["damping_ratio"], m["dominant"],
                     ", ".join(f"{d} {100 * e:.0f}%" for d, e in top)])
    sec.add(f"<p>{len(mech.dofs)} DOFs; undamped natural frequencies, damped frequencies and damping ratios "
            "of M q'' + C q' + K q = 0 at the file's parameter values; the two largest kinetic-energy fractions.</p>")
    sec.add(table_html(["mode", "f [Hz]", "f damped [Hz]", "damping ratio", "dominant DOF", "kinetic energy"], rows))
    png = _drawn_png(lambda p: mode_shapes(modes, p, title=plot_text(f"{mech.model_name}: mechanical mode shapes (unit max)")))
    sec.add(img_html(png, "Mode shapes (unit maximum) of the mechanical subsystem"))
    return sec, modes


def det_map_png(prov, rect, roots, title="", grid=MAP_GRID) -> bytes:
    """``log10 |det T(λ)|`` over ``rect`` with the roots marked (as ``hpsnet roots --map``, coarser)."""
    from .plots import det_map

    return _fig_png(det_map(prov.T, rect, roots, grid=grid, title=title, figsize=(6, 7)))


def roots_section(model, rect, *, inputs=None, use_cache=True, progress=None, max_roots=200):
    """Certified roots and the |det| map; returns (section, roots with Im >= 0 or None)."""
    sec = Section("roots", "Certified roots of the coupled network")
    if all(model.node_kind[n].mechanical for n in model.nodes):
        sec.skip("The model is purely mechanical (no hydraulic nodes): its characteristic roots are the "
                 "eigenvalues of the modal analysis above; no root search.")
        return sec, None
    from hpsnet.assembly.characteristic import provider
    from hpsnet.analysis.roots.window import search

    re0, re1, im0, im1 = rect
    try:
        prov = provider(model, inputs=inputs, use_cache=use_cache)
        if progress:
            progress(f"report: certified roots in Re [{re0:g}, {re1:g}] x Im [{im0:g}, {im1:g}]")
        res = search(prov, rect, progress, max_roots=max_roots)
    except ModelError as exc:
        sec.fail(str(exc))
        return sec, None
    pairs = res.pairs()
    shown = pairs[pairs.imag >= 0] if len(pairs) else pairs
    resid = {complex(r): float(x) for r, x in zip(res.roots, res.residuals)}
    rows = []
    for i, r in enumerate(shown):
        z = -r.real / abs(r) if abs(r) > 0 else 0.0
        rows.append([i + 1, float(r.real), float(r.imag), float(abs(r.imag) / TWO_PI), float(z),
                     f"{resid.get(complex(r), float('nan')):.1e}"])
    sec.add(f"<p>Zeros of det T(λ) of the network form (distributed lines, operating point of the model's "
            f"<code>[analysis.operating_point]</code>) in Re [{re0:g}, {re1:g}] x Im [{im0:g}, {im1:g}] (1/s, rad/s). "
            f"Certified count (argument principle): <b>{int(res.count)}</b>; located {len(res.roots)}; "
            f"{int(res.evaluations)} evaluations; conjugate pairs shown once.</p>")
    if rows:
        sec.add(table_html(["#", "Re λ [1/s]", "Im λ [rad/s]", "f [Hz]", "damping ratio", "residual"], rows))
    if progress:
        progress(f"report: |det T| map ({MAP_GRID[0]} x {MAP_GRID[1]} points)")
    try:
        png = det_map_png(prov, rect, res.roots, title=plot_text(f"{model.name}: log10 |det T(λ)| (network form, coupled)"))
    except ModelError as exc:
        sec.add(f'<p class="note failed">No map: {esc(exc)}</p>')
    else:
        sec.add(img_html(png, "log10 |det T(λ)| over the search rectangle; + certified roots"))
    return sec, shown


def scenarios_section(model, names, *, t_end=None, use_cache=True, progress=None) -> Section:
    sec = Section("time", "Time-domain scenarios")
    from hpsnet.analysis.timedomain import scenario_names

    available = scenario_names(model.raw)
    if not names:
        sec.skip("No scenario chosen (give --scenario NAME, repeatable)"
                 + (f"; the model's scenarios: {', '.join(available)}." if available else "; the model has none."))
        return sec
    from .plots_time import check_panels, plot_result
    from hpsnet.analysis.timedomain import compiled, integrate

    failed = []
    for name in names:
        sec.add(f"<h3>Scenario {esc(name)}</h3>")
        try:
            if progress:
                progress(f"report: simulating scenario {name!r}")
            ct = compiled(model, name, t_end=t_end, use_cache=use_cache)
            sc = ct.scenario
            check_panels(sc, ct.columns, file=model.file)
            res = integrate(ct.problem(), sc, progress=progress)
        except ModelError as exc:
            failed.append(name)
            sec.add(f'<p class="note failed">Not available: {esc(exc)}</p>')
            continue
        st = res.stats
        sec.add(f"<p>{esc(sc.description) + '. ' if sc.description else ''}Simulated {sc.t_end:g} s in "
                f"{st['wall_s']:.2f} s ({esc(st['method'])}, {st['steps']} steps, {st['n_states']} states).</p>")
        derived = [c for c in sc.signals if c in res.columns] or res.columns[: min(len(res.columns), 8)]
        rows = [[c, float(res[c][-1]), float(np.min(res[c])), float(np.max(res[c]))] for c in derived]
        if rows:
            sec.add(table_html(["signal", "final", "min", "max"], rows))
        png = _drawn_png(lambda p: plot_result(res, sc, p, title=plot_text(f"{ct.model_name}: scenario {sc.name}")))
        sec.add(img_html(png, f"Scenario {sc.name}: time plots"))
    if failed:
        sec.status, sec.note = "failed", f"scenario(s) failed: {', '.join(failed)}"
    return sec


def default_frf_input(model) -> str | None:
    """The first source's value: the first component parameter that is an expression of t."""
    for name, comp in model.components.items():
        for pname, spec in type(comp).parameters.items():
            if getattr(spec, "expression", False):
                return f"{name}.{pname}"
    return None


def default_frf_output(model, mech) -> str | None:
    """The first ``[analysis.signals]`` name, else the first DOF, else the first hydraulic node."""
    sig = ((model.raw.get("analysis") or {}).get("signals") or {})
    if isinstance(sig, dict) and sig:
        return next(iter(sig))
    if mech is not None and mech.dofs:
        return mech.dofs[0]
    hyd = [n for n in model.nodes if not model.node_kind[n].mechanical]
    return hyd[0] if hyd else None


def parse_freq(spec: str, *, where="--frf-freq") -> np.ndarray:
    """``LO:HI:N`` (log-spaced) or ``lin:LO:HI:N`` -> frequencies [Hz], as ``hpsnet frf --freq`` reads them."""
    from hpsnet.analysis.frf import parse_freq as frf_parse

    try:
        return frf_parse(spec)
    except ModelError as exc:
        raise ModelError(exc.message, where=where) from None


def frf_section(model, mech, *, frf_input=None, frf_output=None, freq_hz=None, roots=None, modes=None,
                operating=None, use_cache=True, progress=None) -> Section:
    sec = Section("frf", "Frequency response")
    inp = frf_input or default_frf_input(model)
    out = frf_output or default_frf_output(model, mech)
    if inp is None or out is None:
        sec.skip("No frequency response: " + ("the model has no source with an expression value (give --frf-input "
                                               "SOURCE.PARAM)" if inp is None else "no signal, DOF or node to observe "
                                               "(give --frf-output SIGNAL)") + ".")
        return sec
    from hpsnet.analysis.frf import frf as fn

    if progress:
        progress(f"report: frequency response {inp} -> {out} ({len(freq_hz)} frequencies)")
    try:
        res = fn(model, inp, out, np.asarray(freq_hz, float), operating=operating or None, use_cache=use_cache)
    except ModelError as exc:
        sec.fail(str(exc))
        return sec
    f = np.asarray(res.frequency_hz, float)
    mag = np.asarray(res.magnitude, float)
    ph = np.asarray(res.phase_deg, float)
    unit = getattr(res, "input_unit", "") or ""
    where = getattr(res, "where", "") or ""
    sec.add(f"<p>From the input <code>{esc(inp)}</code>{' [' + esc(unit) + ']' if unit else ''} to the output "
            f"<code>{esc(out)}</code> (SI), computed exactly from the network form T(s) (distributed lines) at the "
            f"{esc(where) if where else 'operating point'}; {len(f)} frequencies from {f[0]:g} to {f[-1]:g} Hz. "
            "Other input/output: <code>--frf-input SOURCE.PARAM --frf-output SIGNAL</code>.</p>")
    ok = np.isfinite(mag)
    if ok.any():
        k = int(np.nanargmax(np.where(ok, mag, -np.inf)))
        sec.add(f"<p>Largest magnitude |H| = {esc(fmt(float(mag[k])))} at {esc(fmt(float(f[k])))} Hz "
                f"(phase {esc(fmt(float(ph[k])))} deg).</p>")
    from .plots import pyplot

    plt = pyplot()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    a1.loglog(f, np.where(mag > 0, mag, np.nan), lw=1.2)
    a1.set_ylabel("|H|")
    a1.grid(True, which="both", alpha=0.3)
    a2.semilogx(f, ph, lw=1.2)
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("f [Hz]")
    a2.grid(True, which="both", alpha=0.3)
    marks = []
    if roots is not None and len(roots):
        marks = [float(abs(r.imag) / TWO_PI) for r in roots]
        label = "certified roots"
    elif modes is not None:
        marks = [float(x) for x in modes.frequencies_hz if x > 0]
        label = "natural frequencies"
    marks = [x for x in marks if f[0] <= x <= f[-1]]
    for i, x in enumerate(marks):
        for ax in (a1, a2):
            ax.axvline(x, color="r", lw=0.6, ls=":", label=label if (i == 0 and ax is a1) else None)
    if marks:
        a1.legend(loc="best", fontsize=8)
    a1.set_title(plot_text(f"{model.name}: frequency response {inp} -> {out}"), fontsize=9)
    fig.tight_layout()
    sec.add(img_html(_fig_png(fig), f"Frequency response {inp} -> {out}: magnitude and phase"))
    return sec


# =========================================================================== the report
def build(path, *, scenarios=(), rect=None, t_end=None, frf_input=None, frf_output=None, frf_freq=None,
          inputs=None, max_roots=200, use_cache=True, progress=None) -> tuple[str, list[Section]]:
    """The report's HTML text and its sections for the model file ``path``."""
    from hpsnet.core.version import __version__
    from hpsnet.model.model import as_model

    t0 = time.perf_counter()
    model = as_model(path)
    rect = tuple(rect) if rect is not None else DEFAULT_RE + DEFAULT_IM
    from hpsnet.analysis.timedomain import scenario_names

    known = scenario_names(model.raw)
    for name in scenarios:
        if name not in known:
            raise ModelError(f"unknown scenario {name!r}; scenarios: {', '.join(known) or 'none'}",
                             file=model.file, where="--scenario")
    freq = parse_freq(frf_freq) if frf_freq else np.geomspace(0.5, max(rect[3], 2 * TWO_PI) / TWO_PI, FRF_POINTS)
    if progress:
        progress(f"report: model summary of {model.file}")
    mech = None
    if any(model.node_kind[n].mechanical for n in model.nodes):
        from hpsnet.assembly.system import mechanical

        mech = mechanical(model, use_cache=use_cache)
    prov = provenance(model.file)
    sections = [summary_section(model, mech, prov)]
    sec, modes = modal_section(mech, progress)
    sections.append(sec)
    sec, roots = roots_section(model, rect, inputs=inputs, use_cache=use_cache, progress=progress, max_roots=max_roots)
    sections.append(sec)
    sections.append(scenarios_section(model, list(scenarios), t_end=t_end, use_cache=use_cache, progress=progress))
    sections.append(frf_section(model, mech, frf_input=frf_input, frf_output=frf_output, freq_hz=freq, roots=roots,
                                modes=modes, operating=inputs, use_cache=use_cache, progress=progress))
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    meta = [f"Model file <code>{esc(model.file)}</code>" + (f" -- {esc(model.description)}" if model.description else ""),
            f"Written by hpsnet {esc(__version__)} on {esc(stamp)} in {time.perf_counter() - t0:.1f} s."]
    return page_html(f"hpsnet report: {model.name}", meta, sections), sections
