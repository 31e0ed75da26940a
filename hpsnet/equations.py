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


def render(path: str, *, latex: bool = False) -> str:
    import sympy as sp

    from .system import symbolic

    model, sysm = symbolic(path)
    names = _names(sysm, latex)
    acc = {a: (u, d) for a, u, d in zip(sysm.udd, sysm.u, sysm.dofs)}
    lines = []
    if not latex:
        lines.append(f"# {model.name}: equations of motion, one per DOF ({len(sysm.dofs)} DOFs); x' = dx/dt, x'' = d²x/dt²")
    else:
        lines.append(r"\begin{align}")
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
            lines.append(rf"  {sp.latex(L, symbol_names=names)} &= {sp.latex(R, symbol_names=names)} \\ % {d}")
        else:
            lines.append(f"{d}:  {sp.sstr(L)} = {sp.sstr(R)}")
    if latex:
        lines.append(r"\end{align}")
    if sysm.condensed:
        lines.append(("% " if latex else "# ") + f"massless nodes condensed statically: {', '.join(sysm.condensed)}")
    return "\n".join(lines)
