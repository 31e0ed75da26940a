"""Name look-up helpers shared by the loaders and the command line."""
from __future__ import annotations

import difflib


def suggest(name: str, options) -> str:
    """``"; did you mean 'x'?"`` for the option closest to ``name``, else ``""``.

    Case-only typos (``'j'`` for ``'J'``) are found too: when no option is close as
    written, the comparison is repeated case-insensitively.
    """
    options = list(options)
    close = difflib.get_close_matches(name, options, n=1)
    if not close:  # case-only typos ('j' for 'J')
        lower = {o.lower(): o for o in options}
        close = [lower[c] for c in difflib.get_close_matches(name.lower(), list(lower), n=1)]
    return f"; did you mean {close[0]!r}?" if close else ""
