"""Command-line options shared by subcommands of the core and of plugins (:mod:`hpsnet.core.plugins`).

* :func:`add_inputs` -- ``--input NAME=VALUE`` (repeatable): an operating input at the
  operating point, a quantity read in the unit of the input's declared port kind
  (``--input twist=0.5deg``; a bare number is SI), overriding the model's
  ``[analysis.operating_point]``.  ``--twist VALUE`` is kept as a shorthand for
  ``--input twist=VALUE`` (the steering models' valve input; scripts use it): the one place
  a shorthand is translated.  :func:`inputs` gives the values in SI.
* :func:`add_form` -- ``--form NAME``: the characteristic form of the frequency-domain
  analyses, the built-in ``network`` or one a plugin adds (the CLI extends the choices and
  adds the forms' own options when it loads the plugins).
"""
from __future__ import annotations

import argparse
import sys

from hpsnet.core.plugins import BUILTIN_FORMS

#: ``--NAME VALUE`` options that mean ``--input NAME=VALUE``
SHORTHANDS = {"twist": "valve twist"}


class _InputShorthand(argparse.Action):
    """``--NAME VALUE`` appends ``NAME=VALUE`` to the ``--input`` list."""

    def __call__(self, parser, namespace, values, option_string=None):
        items = list(getattr(namespace, self.dest, None) or [])
        items.append(f"{self.const}={values}")
        setattr(namespace, self.dest, items)


def add_inputs(parser) -> None:
    """``--input NAME=VALUE`` (repeatable) and its shorthands (``--twist VALUE``)."""
    parser.add_argument("--input", dest="inputs", action="append", default=None, metavar="NAME=VALUE",
                        help="an operating input at the operating point, a quantity (e.g. twist=0.5deg; a bare number "
                             "is SI; the unit comes from the input's port kind); repeatable "
                             "(default: the model's [analysis.operating_point], else 0)")
    for name, what in SHORTHANDS.items():
        parser.add_argument(f"--{name}", dest="inputs", action=_InputShorthand, const=name, metavar="VALUE",
                            help=f"shorthand for --input {name}=VALUE ({what})")


def inputs(args, model) -> dict[str, float]:
    """The ``--input`` values of ``args`` in SI, checked against the inputs ``model`` declares."""
    from hpsnet.model.inputs import parse_assignments, resolve

    return resolve(model, parse_assignments(getattr(args, "inputs", None)), origin="--input")


def add_form(parser):
    """``--form NAME`` (built-in forms; the CLI adds the plugins' when it loads them)."""
    act = parser.add_argument("--form", choices=list(BUILTIN_FORMS), default="network",
                              help="characteristic form: network (default, the physically consistent coupled problem "
                                   "from the graph) or a form a plugin adds")
    parser.form_action = act          # marks the parser as taking forms (see hpsnet.cli.app)
    return act


def progress_printer(enabled):
    """A progress callback printing ``[hpsnet] msg`` lines on stderr, or None when not ``enabled``."""
    if not enabled:
        return None

    def say(msg):
        print(f"[hpsnet] {msg}", file=sys.stderr, flush=True)

    return say



def print_notes(notes) -> None:
    """The components' notes on a linear analysis (:mod:`hpsnet.assembly.notes`), one line each."""
    for n in notes or ():
        print(f"note: {n}")


def provider_notes(prov) -> list[str]:
    """The components' notes at a frequency-domain provider's linearisation point (the built-in
    network form; a plugin's form carries none)."""
    cn = getattr(prov, "cn", None)
    model = getattr(cn, "_model", None)
    if model is None:
        return []
    from hpsnet.assembly.notes import linear_notes

    return linear_notes(model, getattr(cn, "op", None))
