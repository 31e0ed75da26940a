"""Table 4.2 reproduced by models/hps_typical.toml (literal N reading), and the
kinematic variant's documented errors -- against the thesis's printed table."""
from pathlib import Path

import numpy as np
import pytest

from hpsnet.analysis.modal import analyse
from hpsnet.assembly.system import mechanical

MODELS = Path(__file__).resolve().parents[1] / "models"

# thesis Table 4.2 (copied here; the project must not read ../shared at test time)
TABLE_4_2 = [
    (2.45, {"housing", "body", "hub_L", "hub_R"}),
    (21.02, {"pinion"}),
    (21.45, {"wheel_L", "wheel_R", "tyre_L.patch", "tyre_R.patch"}),
    (60.83, {"tyre_L.patch", "tyre_R.patch"}),
    (60.87, {"tyre_L.patch", "tyre_R.patch"}),
    (72.85, {"hub_L", "hub_R"}),
    (74.42, {"hub_L", "hub_R"}),
    (137.31, {"column"}),
    (175.57, {"pinion"}),
    (221.38, {"housing"}),
    (1472.05, {"pinion"}),
]


def _modes(name):
    cm = mechanical(MODELS / name, use_cache=False)
    M, C, K = cm.matrices()
    return cm, analyse(M, C, K, cm.dofs)


def test_hps_typical_reproduces_table_4_2():
    cm, modes = _modes("hps_typical.toml")
    f = modes.frequencies_hz
    assert modes.rigid.sum() == 1 and f[0] == 0.0          # one rigid-body mode, reported at 0 Hz
    assert len(f) == 12
    matches = 0
    for k, (ft, dom) in enumerate(TABLE_4_2, start=1):
        assert f[k] == pytest.approx(ft, rel=5e-3), f"mode {k}: {f[k]:.4f} Hz vs thesis {ft}"
        assert abs(f[k] / ft - 1) < 1e-5                       # the calibration is in fact exact
        matches += modes.dominant(k) in dom
    assert matches >= 8, f"only {matches}/11 dominant components as in Table 4.2"
    assert matches == 10                                        # documented: 137.31 Hz shows the pinion


def test_hps_typical_parameters_are_plausible():
    cm, _ = _modes("hps_typical.toml")
    v = dict(zip(cm.names, cm.values))
    assert v["J_SW"] == 0.03 and v["K_B"] == 95 and v["m_R"] == 4.5      # Table 4.1
    assert v["N"] == pytest.approx(1.04e-4)                               # Table 4.1, literal m/rad
    assert 0.002 <= v["J_C"] <= 0.05 and 1e-5 <= v["J_P"] <= 2e-3
    assert 0.3 <= v["J_FW"] <= 3 and 0.005 <= v["J_CP"] <= 0.5
    assert 1e4 <= v["K_TT"] <= 1e5 and 5e4 <= v["K_TL"] <= 5e5
    assert 300 <= v["m_V"] <= 1200 and 10 <= v["m_T"] <= 50
    assert 1e8 <= v["K_P"] / v["N"] ** 2 <= 1e9                           # rack-side mesh stiffness


def test_hps_kinematic_reading_and_its_errors():
    cm, modes = _modes("hps_kinematic.toml")
    v = dict(zip(cm.names, cm.values))
    assert v["N"] == pytest.approx(1.04e-4 * 180 / np.pi)                 # m/deg reading
    assert 18 <= v["l"] / v["N"] <= 26.01                                 # thesis wheel angles: l/N ~ 22
    f = modes.frequencies_hz[1:]
    err = np.abs(f / np.array([t for t, _ in TABLE_4_2]) - 1)
    assert err.max() == pytest.approx(0.0532, abs=0.002)                  # as documented in the file header
    matches = sum(modes.dominant(k + 1) in d for k, (_, d) in enumerate(TABLE_4_2))
    assert matches == 8
