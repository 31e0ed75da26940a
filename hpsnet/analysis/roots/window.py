"""A certified root search over a window given as options (``--re MIN MAX --im MIN MAX``, ``--max-roots``):
what ``hpsnet roots``, the report and scripts share.  A failure is one line that advises a window."""
from __future__ import annotations

from hpsnet.core.errors import ModelError


def _options(rect) -> str:
    re0, re1, im0, im1 = rect
    return f"--re {re0:g} {re1:g} --im {im0:g} {im1:g}"


def cli_message(exc, rect) -> str:
    """A root-search error in the command line's terms: the options that change what it advises
    (``--re``/``--im``, ``--max-roots``) with values inside the window."""
    msg = str(exc)
    shift = getattr(exc, "edge_shift", None)
    if shift is not None:
        par, (out, inward) = shift
        k = ("re_min", "re_max", "im_min", "im_max").index(par)
        alts = []
        for v in (out, inward):
            r = list(rect)
            r[k] = v
            if r[0] < r[1] and r[2] < r[3]:
                alts.append(_options(r))
        head = msg.split(" Shift that edge", 1)[0]
        return head + (f" Shift that edge slightly, e.g. {' or '.join(alts)}." if alts else " Shift that edge slightly.")
    many = getattr(exc, "too_many", None)
    if many is not None:
        n, limit, sug = many
        return (f"{n} roots in the rectangle, more than --max-roots {limit}; use a smaller rectangle, e.g. "
                f"{_options(sug)}, or give --max-roots {n}")
    return msg


def search(prov, rect, progress=None, max_roots=200):
    """The certified roots of ``prov.T`` in the window ``rect`` = (re0, re1, im0, im1); a search that cannot
    certify the window is a one-line :class:`~hpsnet.core.errors.ModelError` in the window's option terms."""
    from .search import RootSearchError, find_roots

    if max_roots < 1:
        raise ModelError(f"must be >= 1, got {max_roots}", where="--max-roots")
    try:
        return find_roots(lambda s: prov.T(s), lambda s: prov.dT(s), rect, progress=progress, max_roots=max_roots)
    except RootSearchError as exc:
        raise ModelError(cli_message(exc, rect)) from None
