"""Printing the equations of motion per DOF (like thesis eqs 3.1–3.12).

Each DOF's balance Σ (flows into components) = 0 is printed with the inertia
term on the left and every other component's contribution, unexpanded, on the
right, so a spring reads K_B*(column - pinion) rather than expanded terms.
"""
from __future__ import annotations


def _names(sysm, latex: bool) -> dict:
    import sympy as sp

    out = {}
    if not latex:
        return out
    for p in sysm.params:
        if "." in p.name:
            comp, par = p.name.split(".", 1)
            out[p] = r"%s_{\mathrm{%s}}" % (sp.latex(sp.Symbol(par)), comp.replace("_", r"\_"))
    for d, kind, u, ud, udd in zip(sysm.dofs, sysm.kinds, sysm.u, sysm.ud, sysm.udd):
        base = r"\theta" if kind == "rot" else "x"
        sub = r"\mathrm{%s}" % d.replace("_", r"\_")
        out[u] = f"{base}_{{{sub}}}"
        out[ud] = rf"\dot{{{base}}}_{{{sub}}}"
        out[udd] = rf"\ddot{{{base}}}_{{{sub}}}"
    return out


def equations(path, *, latex: bool = False) -> dict:
    """The equations of motion as data: ``{"model", "dofs": [{"dof", "lhs", "rhs"}], "condensed"}``, each
    side as sympy text (``latex``: LaTeX) -- what :func:`render` prints and ``equations --json`` gives."""
    import sympy as sp

    from hpsnet.assembly.system import symbolic

    model, sysm = symbolic(path)
    names = _names(sysm, latex)
    rows = []
    for d, ua in zip(sysm.dofs, sysm.udd):
        lhs, rhs = [], []
        for comp, expr in sysm.contributions[d]:
            # flows are linear in the acceleration: split off the inertia term without expanding the rest
            inert = sp.expand(expr).coeff(ua) * ua if expr.has(ua) else sp.Integer(0)
            rest = expr.subs(ua, 0) if inert != 0 else expr
            if inert != 0:
                lhs.append(inert)
            if rest != 0:
                rhs.append(-rest)
        nl = [n for n in (sysm.nonlinear[sysm.dofs.index(d)],) if n != 0]
        for n in nl:
            rhs.append(-n)
        L = sp.Add(*lhs, evaluate=False) if lhs else sp.Integer(0)
        R = sp.Add(*rhs, evaluate=False) if rhs else sp.Integer(0)
        if latex:
            rows.append({"dof": d, "lhs": sp.latex(L, symbol_names=names), "rhs": sp.latex(R, symbol_names=names)})
        else:
            rows.append({"dof": d, "lhs": sp.sstr(L), "rhs": sp.sstr(R)})
    return {"model": model.name, "dofs": rows, "condensed": list(sysm.condensed)}


def render(path: str, *, latex: bool = False) -> str:
    eq = equations(path, latex=latex)
    lines = []
    if not latex:
        lines.append(f"# {eq['model']}: equations of motion, one per DOF ({len(eq['dofs'])} DOFs); x' = dx/dt, x'' = d²x/dt²")
    else:
        lines.append(r"\begin{align}")
    for r in eq["dofs"]:
        if latex:
            lines.append(rf"  {r['lhs']} &= {r['rhs']} \\ % {r['dof']}")
        else:
            lines.append(f"{r['dof']}:  {r['lhs']} = {r['rhs']}")
    if latex:
        lines.append(r"\end{align}")
    if eq["condensed"]:
        lines.append(("% " if latex else "# ") + f"massless nodes condensed statically: {', '.join(eq['condensed'])}")
    return "\n".join(lines)
