"""The CLI's outputs: matrices/modal/sensitivity --json, equations (text, LaTeX),
``python -m hpsnet``, ``modal --plot``."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hpsnet.cli.app import main

ROOT = Path(__file__).parents[1]
MODEL = ROOT / "models" / "hps_typical.toml"
DOFS = ["steering_wheel", "column", "pinion", "housing", "rack", "wheel_L", "wheel_R",
        "tyre_L.patch", "tyre_R.patch", "hub_L", "hub_R", "body"]


def test_matrices_json(run_cli):
    d = run_cli.json("matrices", str(MODEL), "--json")
    assert set(d) == {"dofs", "M", "C", "K"}
    assert d["dofs"] == DOFS
    n = len(DOFS)
    for key in ("M", "C", "K"):
        A = d[key]
        assert isinstance(A, list) and len(A) == n
        assert all(isinstance(r, list) and len(r) == n for r in A)
        A = np.array(A, dtype=float)
        np.testing.assert_allclose(A, A.T, atol=1e-9 * np.abs(A).max())
    M = np.array(d["M"])
    assert M[0, 0] == pytest.approx(0.03)     # J_SW, Table 4.1
    C = np.array(d["C"])
    i = DOFS.index("wheel_L")
    j = DOFS.index("tyre_L.patch")
    assert C[i, i] == pytest.approx(25.0) and C[i, j] == pytest.approx(-25.0)


def test_matrices_json_agrees_with_no_cache_and_table(capsys, run_cli):
    a = run_cli.json("matrices", str(MODEL), "--json")
    b = run_cli.json("matrices", str(MODEL), "--json", "--no-cache")
    assert a == b
    assert main(["matrices", str(MODEL)]) == 0
    out = capsys.readouterr().out
    assert "12 DOFs" in out and "steering_wheel" in out


def test_modal_json_details(run_cli):
    modes = run_cli.json("modal", str(MODEL), "--json", "--details")["modes"]
    assert modes[0]["rigid"] is True and not any(m["rigid"] for m in modes[1:])
    for m in modes[1:]:
        assert m["damped_frequency_hz"] > 0 and len(m["eigenvalue"]) == 2


def test_modal_json(run_cli):
    d = run_cli.json("modal", str(MODEL), "--json")
    assert "modes" in d
    modes = d["modes"]
    assert len(modes) == len(DOFS)
    f = [m["frequency_hz"] for m in modes]
    assert f == sorted(f)
    assert f[0] == 0.0
    assert sum(1 for m in modes if m["frequency_hz"] == 0.0) == 1
    for m in modes:
        assert set(m) == {"frequency_hz", "damping_ratio", "dominant", "shape", "energy"}   # exactly the contract
        assert m["dominant"] in DOFS
        assert set(m["shape"]) == set(DOFS) and set(m["energy"]) == set(DOFS)
        sh = np.array([m["shape"][k] for k in DOFS])
        assert np.max(np.abs(sh)) == pytest.approx(1.0, abs=1e-12)
        assert m["shape"][m["dominant"]] == pytest.approx(1.0, abs=1e-12)
        en = np.array([m["energy"][k] for k in DOFS])
        assert en.sum() == pytest.approx(1.0, abs=1e-9)
        assert np.all(en >= -1e-12)
        assert 0.0 <= m["damping_ratio"] < 1.0
    # only the tyre twist is damped: some mode has a positive damping ratio
    assert any(m["damping_ratio"] > 0 for m in modes)


def test_modal_table(capsys):
    assert main(["modal", str(MODEL)]) == 0
    out = capsys.readouterr().out
    assert "dominant" in out and "12 DOFs" in out


def test_equations_one_line_per_dof(capsys):
    assert main(["equations", str(MODEL)]) == 0
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if ln.strip() and not ln.startswith("#")]
    assert len(lines) == len(DOFS)
    for d, ln in zip(DOFS, lines):
        assert ln.startswith(d + ":"), ln
        assert "=" in ln
    # thesis eq 3.3 style terms survive unexpanded on the pinion line
    pin = lines[DOFS.index("pinion")]
    assert "K_B" in pin and "K_P" in pin and "N" in pin


def test_equations_latex(capsys):
    assert main(["equations", str(MODEL), "--latex"]) == 0
    out = capsys.readouterr().out
    assert r"\begin{align}" in out and r"\end{align}" in out
    body = [ln for ln in out.splitlines() if "&=" in ln]
    assert len(body) == len(DOFS)
    for d in DOFS:
        assert any(ln.rstrip().endswith("% " + d) for ln in body), d


def test_sensitivity_json(capsys, run_cli):
    d = run_cli.json("sensitivity", str(MODEL), "--json")
    assert set(d) >= {"parameters", "values", "modes"}
    assert len(d["modes"]) == len(DOFS)
    for m in d["modes"]:
        assert set(m["df_dp"]) == set(d["parameters"])
        assert m["dominant"] in DOFS
    assert "K_B" in d["parameters"]
    assert main(["sensitivity", str(MODEL)]) == 0
    assert "normalised sensitivities" in capsys.readouterr().out


def test_python_dash_m_check(tmp_path):
    env = dict(os.environ, HPSNET_CACHE_DIR=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "-m", "hpsnet", "check", str(MODEL)], capture_output=True, text=True,
                       env=env, cwd=str(ROOT), timeout=300)
    assert r.returncode == 0, r.stderr
    assert "OK" in r.stdout and "12 DOFs" in r.stdout
    r = subprocess.run([sys.executable, "-m", "hpsnet", "check", str(tmp_path / "nope.toml")], capture_output=True,
                       text=True, env=env, cwd=str(ROOT), timeout=300)
    assert r.returncode == 2
    assert r.stderr.startswith("hpsnet: error:") and "Traceback" not in r.stderr


def test_modal_plot_writes_png(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "modes.png"
    assert main(["modal", str(MODEL), "--plot", str(out)]) == 0
    assert out.exists() and out.stat().st_size > 1000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "mode shapes drawn" in capsys.readouterr().out


def test_no_subcommand_is_usage_error(capsys):
    assert main([]) == 2
