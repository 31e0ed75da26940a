"""Notes that components attach to linear analyses.

A linear analysis (modal, roots, frf, check's small-signal network) linearises every component
at one point: the mechanical assembly at the reference configuration u = 0 (every mechanical
node potential 0), the hydraulic network at its steady operating point.  A component whose
small-signal form depends on where that point lies -- an end stop open or in contact, a relief
valve closed or open -- says so by defining

    def linear_note(self, at) -> str | None

``at.x(port)`` is the potential of the component's port at the linearisation point (a float), or
``None`` when the analysis does not fix it (hydraulic pressures in a mechanical-only analysis);
``self.values`` holds the parameters' SI values.  :func:`linear_notes` collects the notes as
``"component 'NAME' (TYPE): NOTE"`` lines for the analyses to print (and their ``--json`` to
carry as ``notes``).  The framework never names a component: it only calls the method.
"""
from __future__ import annotations


class LinearisationPoint:
    """The potentials of one component's ports at a linearisation point."""

    def __init__(self, model, cname: str, potentials: dict):
        self._model, self._cname, self._pot = model, cname, potentials

    def x(self, port: str):
        node = self._model.port_node[(self._cname, port)]
        v = self._pot.get(node)
        return None if v is None else float(v)


def linear_notes(model, op=None) -> list[str]:
    """The components' notes at the reference configuration (mechanical potentials 0) and, with
    ``op`` (an :class:`~hpsnet.assembly.operating.OperatingPoint`), the hydraulic operating point."""
    pot = {n: 0.0 for n in model.nodes if model.node_kind[n].mechanical}
    if op is not None:
        pot.update({n: v for n, v in op.as_dict().items() if n in model.nodes})
    out = []
    for cname, comp in model.components.items():
        fn = getattr(comp, "linear_note", None)
        if not callable(fn):
            continue
        note = fn(LinearisationPoint(model, cname, pot))
        if note:
            out.append(f"component {cname!r} ({comp.type_name()}): {note}")
    return out
