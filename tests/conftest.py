"""Fixtures shared by the test modules.

* The derivation cache (autouse): every test runs with ``HPSNET_CACHE_DIR`` set to ONE directory
  per test session, ``<basetemp>/hpsnet-cache``, so the user's cache is never touched and what one
  test derives (the thesis models' systems, their generated code) the others reuse.  No test relies
  on a cold cache: entries are keyed on the model's content and the code version, and a hit takes
  the caller's run-time fields (file name, scenario).  A test that needs a cold cache -- a fresh
  ``python -m hpsnet`` process, say -- gives its process its own directory, or derives with
  ``use_cache=False``.  ``cache_dir`` is that directory's path (session scope: module-scoped
  fixtures may depend on it).  ``HPSNET_KERNEL=python`` too: the integrations run on the python kernel
  unless a test asks for the compiled one (tests/test_compiled.py).
* ``run_cli``: ``hpsnet.cli.app.main`` in-process, output captured: ``code, out, err = run_cli("check",
  path)`` (arguments are converted with ``str``; one list argument works too);
  ``run_cli.json(...)`` asserts exit 0 and parses stdout; ``run_cli.error(...)`` asserts a user
  error (exit 2, ``hpsnet: error:`` on stderr, no traceback) and returns stderr.
* ``write_model(text, name="model.toml")``: the TOML text (dedented) written to the test's
  ``tmp_path``; returns the ``Path``.
* The bundled models: ``models_dir``, ``hps_typical``, ``hps_kinematic``, ``hps_hydraulic_demo``
  (``Path`` objects).
* Hypothesis draws the same examples on every machine and every run (profile ``hpsnet``,
  ``derandomize``): a property test's verdict must not be a lottery on a fresh clone.  Set
  ``HPSNET_HYPOTHESIS=explore`` for fresh random examples each run, to look for new failures
  (and pin what it finds with ``@example``, as tests/test_tables.py does).
"""
from __future__ import annotations

import json
import os
import textwrap
from pathlib import Path

import pytest

MODELS = Path(__file__).resolve().parents[1] / "models"

try:
    from hypothesis import settings as _hyp_settings
except ImportError:  # pragma: no cover - the test extra brings it
    _hyp_settings = None
if _hyp_settings is not None:
    _hyp_settings.register_profile("hpsnet", derandomize=True, database=None)
    _hyp_settings.register_profile("explore", derandomize=False, database=None)
    _hyp_settings.load_profile("explore" if os.environ.get("HPSNET_HYPOTHESIS") == "explore" else "hpsnet")


# ------------------------------------------------------------------------------ derivation cache
@pytest.fixture(scope="session", autouse=True)
def cache_dir(tmp_path_factory):
    """The session's cache directory (``HPSNET_CACHE_DIR`` for every test)."""
    d = tmp_path_factory.getbasetemp() / "hpsnet-cache"
    d.mkdir(exist_ok=True)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HPSNET_CACHE_DIR", str(d))
        # the python kernel by default: compiling a model's kernels with numba takes seconds, per model and per
        # session; tests/test_compiled.py runs the compiled kernel (HPSNET_KERNEL unset or "compiled") and
        # checks it against this one
        mp.setenv("HPSNET_KERNEL", "python")
        yield d


# ------------------------------------------------------------------------------ the CLI in-process
class CliRunner:
    """``hpsnet.cli.app.main`` with stdout/stderr captured by ``capsys``."""

    def __init__(self, capsys):
        self._capsys = capsys

    def __call__(self, *argv):
        """(exit code, stdout, stderr) of ``hpsnet ARGV...`` (everything printed since the last read)."""
        from hpsnet.cli.app import main

        if len(argv) == 1 and isinstance(argv[0], (list, tuple)):
            argv = tuple(argv[0])
        code = main([str(a) for a in argv])
        out, err = self._capsys.readouterr()
        return code, out, err

    def json(self, *argv):
        """The parsed JSON on stdout; the command must succeed."""
        code, out, err = self(*argv)
        assert code == 0, err
        return json.loads(out)

    def error(self, *argv):
        """A user error: exit 2, an 'hpsnet: error:' message, no traceback; returns stderr."""
        code, out, err = self(*argv)
        assert code == 2, (out, err)
        assert "Traceback" not in err and err.startswith("hpsnet: error:")
        return err


@pytest.fixture
def run_cli(capsys):
    return CliRunner(capsys)


# ------------------------------------------------------------------------------ model files
@pytest.fixture
def write_model(tmp_path):
    def write(text: str, name: str = "model.toml") -> Path:
        p = tmp_path / name
        p.write_text(textwrap.dedent(text))
        return p

    return write


@pytest.fixture(scope="session")
def models_dir() -> Path:
    return MODELS


@pytest.fixture(scope="session")
def hps_typical() -> Path:
    return MODELS / "hps_typical.toml"


@pytest.fixture(scope="session")
def hps_kinematic() -> Path:
    return MODELS / "hps_kinematic.toml"


@pytest.fixture(scope="session")
def hps_hydraulic_demo() -> Path:
    return MODELS / "hps_hydraulic_demo.toml"
