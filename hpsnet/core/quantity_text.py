"""A guard for quantity strings ("1200 rpm", "0.03 kg*m^2") before pint reads them.

pint parses with its own tokenizer and evaluator (no Python ``eval``; names are only looked up
as units), but it evaluates integer powers exactly (``"9**9**9 m"`` never returns) and its string
preprocessing is quadratic in the length of a run of digits.  :func:`check_quantity_text` bounds
both; :func:`hpsnet.core.units.to_si` calls it before pint.
"""
from __future__ import annotations

import re

from .errors import ModelError

MAX_QUANTITY_LENGTH = 200  # characters of a quantity string ("0.03 kg*m^2")
MAX_EXPONENT = 1000        # |n| of a numeric exponent


def _show(text: str, n: int = 80) -> str:
    r = repr(text)
    return r if len(r) <= n else r[: n - 5] + "...'" + f" ({len(text)} characters)"


_QUANTITY_JUNK = set("[]{}'\";:=!@#$&|<>?~`\\")     # '%' stays: pint reads "5 %" as 5 percent
_SUPERSCRIPT = re.compile(r"⁻?[⁰¹²³⁴⁵⁶⁷⁸⁹]+(?:\.[⁰¹²³⁴⁵⁶⁷⁸⁹]*)?")
_SUPER_TABLE = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹·⁻", "0123456789*-")
# the right operand of a power: a plain signed number, or one (optionally a fraction) in parentheses
_EXPONENT = re.compile(r"\s*(?:[-+]?\s*(?P<a>\d+(?:\.\d*)?|\.\d+)(?![\w.])"
                       r"|\(\s*[-+]?\s*(?P<b>\d+(?:\.\d*)?|\.\d+)\s*(?:/\s*(?P<c>\d+(?:\.\d*)?)\s*)?\))")


def check_quantity_text(text: str, *, what: str, file: str | None = None) -> None:
    """Raise :class:`ModelError` unless ``text`` is safe to give to pint (``ureg.Quantity(text)``).

    pint parses with its own tokenizer and evaluator (``pint.pint_eval.build_eval_tree``):
    names are only ever looked up as units, so no code runs.  But it evaluates integer
    arithmetic exactly (``"9**9**9 m"`` never returns) and its string preprocessor is
    quadratic in the length of a run of digits (10 000 digits: 1 s).  This guard bounds the
    length to :data:`MAX_QUANTITY_LENGTH`, rejects control characters and the characters pint's
    tokenizer silently drops or misreads (brackets, braces, quotes, ``;`` ...), and allows a power
    (``**``, ``^``, superscript digits) only with a plain number of magnitude <= 1000 as
    exponent (``m^2``, ``s**-1``, ``m**(1/2)``), not followed by another power and not
    applied to a parenthesised group that itself contains a power.
    """
    if not isinstance(text, str):
        return
    s = text.strip()
    if len(s) > MAX_QUANTITY_LENGTH:
        raise ModelError(f"quantity text too long: {len(s)} characters (at most {MAX_QUANTITY_LENGTH})",
                         file=file, where=what)
    for i, ch in enumerate(s):
        if (ord(ch) < 32 and ch != "\t") or ord(ch) == 127:
            raise ModelError(f"cannot read {_show(text)} as a quantity: control character U+{ord(ch):04X} at position "
                             f"{i + 1}", file=file, where=what)
        if ch in _QUANTITY_JUNK:
            # pint's tokenizer drops or misreads these: "[1][0] m" is 0 m, "f'{1}' m" is 1 m
            raise ModelError(f"cannot read {_show(text)} as a quantity: character {ch!r} at position {i + 1} "
                             "(a quantity is a number and a unit: 0.03 kg*m^2)", file=file, where=what)
    s = _SUPERSCRIPT.sub(lambda m: "**(" + m.group(0).translate(_SUPER_TABLE) + ")", s).replace("^", "**")
    pos = 0
    while True:
        i = s.find("**", pos)
        if i < 0:
            break
        m = _EXPONENT.match(s, i + 2)
        bad = None
        if m is None:
            bad = "the exponent of a power must be a plain number (m^2, s**-1, m**(1/2))"
        else:
            num = float(m.group("a") or m.group("b"))
            if num > MAX_EXPONENT:
                bad = f"exponent {num:g} too large (at most {MAX_EXPONENT})"
            elif re.match(r"\s*\*\*", s[m.end():]):
                bad = "chained powers (a**b**c)"
        if bad is None:
            j = i - 1
            while j >= 0 and s[j] in " \t":
                j -= 1
            if j >= 0 and s[j] == ")":
                depth, k = 0, j
                while k >= 0:
                    depth += {")": 1, "(": -1}.get(s[k], 0)
                    if depth == 0:
                        break
                    k -= 1
                if "**" in s[max(k, 0):j]:
                    bad = "a power of a group that contains a power ((a**b)**c)"
        if bad:
            raise ModelError(f"cannot read {_show(text)} as a quantity: {bad}", file=file, where=what)
        pos = i + 2
