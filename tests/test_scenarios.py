"""Time-domain scenarios of the thesis (4.3, Figs 4.12-4.18) and the test rig (ch. 8) on the calibrated models.

hps_kinematic's shudder (issue 11; README "Time domain"): the tyres' ground friction builds up with the patch rotation
and falls with its sliding speed (tyre.Tyre ground = "stribeck"), a negative damper on the light contact patch that is
zero at rest and grows with the steering rate; with the valve loop it makes the ~21 Hz pinion/patch mode self-excited
while the wheel is turned at 3-4 rad/s, and the oscillation saturates into a limit cycle (stick-slip).  The speed
scenarios start with a C1 ramp over 0.2 s, so nothing rings at the start.

What is tested is the mechanism and its margins, never a threshold on a start-up transient:
* growth rates: from the band envelope (a fit of its logarithm) and from the eigenvalues of the model linearised along
  the simulated trajectory -- the ~21 Hz mode is stable at the start and unstable once the load has built up at 3-4 rad/s,
  and stays stable (< -2 1/s) at 0.2 rad/s;
* levels relative to the boost level (the median |boost| over 1-2 s), with the margins measured over 200 random
  +-5 % variants of eight parameters (studies/shudder_robustness_*.toml, README "Time domain": worst cases 0.22 / 0.31
  against the required 0.10, an onset difference of >= 0.27 s against 0.2 s, rate_0p2 <= 0.0003 against 0.02);
* the start excluded (t > 0.3 s), and a quiet start checked as such (the envelope over 0.3-0.5 s).

hps_typical (literal ratio 1.04e-4 m/rad) does not shudder in rate_3: a pinion turn moves the rack only 0.65 mm, so at
3 rad/s the rack crawls at 0.31 mm/s, inside the tanh region of the rack friction, which damps the pinion mode.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hpsnet.analysis import timedomain as td
from hpsnet.cli.app import main
from hpsnet.analysis.modal import analyse
from hpsnet.analysis.linearise import band_max, linearise_state
from hpsnet.model.model import load
from hpsnet.analysis.postprocess import dominant_frequency, envelope_growth, oscillation_onset, shudder
from hpsnet.assembly.system import mechanical

MODELS = Path(__file__).resolve().parents[1] / "models"
KIN = str(MODELS / "hps_kinematic.toml")
TYP = str(MODELS / "hps_typical.toml")


_RUNS: dict = {}


def _run(path, scen, t_end, values=None):
    key = (path, scen, t_end, json.dumps(values, sort_keys=True))
    if key not in _RUNS:
        ct = td.compiled(path, scen, t_end=t_end)
        r = td.integrate(ct.problem(ct.param_vector(values)), ct.scenario, keep_states=True)
        assert r.complete
        r.prob = ct.problem(ct.param_vector(values))
        _RUNS[key] = r
    return _RUNS[key]


def _at(r, name, t):
    return float(np.interp(t, r.t, r[name]))


def _osc(r):
    o = oscillation_onset(r.t, r["boost_force"])
    o["growth_08_12"] = envelope_growth(r.t, o["envelope"], (0.8, 1.2))
    return o


def _linearised_re(r, t, band=(15.0, 30.0)):
    """max Re of the eigenvalues in ``band`` [Hz] of the model linearised at the simulated state at time ``t``."""
    j = int(np.argmin(np.abs(r.t - t)))
    _, lam = linearise_state(r.prob, r.states[:, j], float(r.t[j]))
    z = band_max(lam, band)
    return float(z.real), float(z.imag / (2 * math.pi))


@pytest.fixture(scope="module")
def modal_pair():
    """The two undamped ~20 Hz modes of the mechanical subsystem (pinion, tyre twist) of hps_kinematic."""
    cm = mechanical(KIN, use_cache=False)
    M, C, K = cm.matrices()
    f = analyse(M, C, K, cm.dofs).frequencies_hz
    near = sorted(x for x in f if 15.0 < x < 30.0)
    assert len(near) == 2
    return near


# --------------------------------------------------------------------------- the initial state
def test_initial_state_is_determined_and_reported():
    """The bristle states have no restoring equation at rest: they are pinned (to 0) and reported, never guessed."""
    r = _run(KIN, "rate_3", 2.0)
    init = r.stats["initial_state"]
    assert init["pinned"] == ["tyre_L.z", "tyre_R.z"], init
    assert init["method"] == "newton" and init["condition_margin"] > 1e-8, init
    zi = [r.prob.ct.states.index(n) for n in init["pinned"]]
    assert np.all(r.states[zi, 0] == 0.0)


def test_start_converges_with_pipe_segments():
    """The boost force at 0.3 s of rate_3 agrees to 0.1 % for 4 / 8 / 16 / 32 segments per line (it did not while the
    bristle states were left to a least-squares guess: 192.11 / 194.48 / 192.32 / 199.70 N)."""
    base = load(KIN)
    lines = [c for c, comp in base.components.items() if "n_segments" in comp.parameters]
    assert len(lines) >= 4
    boost = []
    for n in (4, 8, 16, 32):
        m = base.variant(set={f"{c}.n_segments": n for c in lines})
        boost.append(_at(td.simulate(m, "rate_3", t_end=0.3), "boost_force", 0.3))
    assert max(boost) / min(boost) - 1 < 1e-3, boost


# --------------------------------------------------------------------------- shudder at 3 and 4 rad/s
@pytest.mark.parametrize("scen", ["rate_3", "rate_4"])
def test_fast_rates_shudder_at_the_model_mode(scen, modal_pair):
    r = _run(KIN, scen, 2.0)
    o = _osc(r)
    assert o["reach_s"] is not None and o["reach_s"] <= 2.0, o          # reaches 10 % of the boost level by 2 s
    assert o["peak"] >= 0.12, o["peak"]                                   # worst variant 0.22 (rate_3), 0.31 (rate_4)
    assert o["start"] < 0.04, o["start"]                                  # a quiet start: worst variant 0.018
    assert o["growth_08_12"] > 1.5, o["growth_08_12"]                     # it grows (nominal 3.5 / 5.0 1/s)
    f = o["frequency_hz"]
    assert 19.0 < f < 25.0, f
    lo, hi = modal_pair                                                   # between the undamped ~20 Hz modes
    assert 0.95 * lo < f < 1.05 * hi, (f, modal_pair)


@pytest.mark.parametrize("scen", ["rate_3", "rate_4"])
def test_fast_rates_saturate_into_a_limit_cycle(scen):
    """Not a blow-up: the envelope over 1.75-1.95 s is within 20 % of that over 1.55-1.75 s (nominal 0.97), and the
    oscillation stays bounded (its amplitude 20-31 % of the boost level)."""
    r = _run(KIN, scen, 2.0)
    env = _osc(r)["envelope"]
    a = np.nanmean(env[(r.t >= 1.55) & (r.t <= 1.75)])
    b = np.nanmean(env[(r.t >= 1.75) & (r.t <= 1.95)])
    assert 0.8 < b / a < 1.2, (a, b)


@pytest.mark.parametrize("scen, t_late", [("rate_3", 0.9), ("rate_4", 0.6)])
def test_the_mode_turns_unstable_along_the_trajectory(scen, t_late):
    """The mechanism, from the eigenvalues: the ~21 Hz mode of the model linearised along the simulated trajectory is
    stable at the start and unstable once the load has built up (nominal: rate_3 -0.4 -> +3.6 1/s, rate_4 +0.1 -> +7.5)."""
    r = _run(KIN, scen, 2.0)
    re0, _ = _linearised_re(r, 0.15)
    re1, f1 = _linearised_re(r, t_late)
    assert re0 < 0.5, re0
    assert re1 > 1.0, (re1, f1)
    assert 19.0 < f1 < 25.0, f1


def test_onset_later_at_3_than_at_4_rad_s():
    """Thesis 4.3.1: rate_3 shudders from ~1.0 s, rate_4 from ~0.5 s.  Onset: the envelope first passes 5 % of the boost
    level after 0.3 s (nominal 1.19 s / 0.80 s; worst variant difference 0.27 s)."""
    o3, o4 = _osc(_run(KIN, "rate_3", 2.0)), _osc(_run(KIN, "rate_4", 2.0))
    assert o3["onset_s"] is not None and o4["onset_s"] is not None
    assert o3["onset_s"] >= o4["onset_s"] + 0.2, (o3["onset_s"], o4["onset_s"])


# --------------------------------------------------------------------------- no shudder at 0.2 rad/s
def test_rate_0p2_no_shudder():
    r = _run(KIN, "rate_0p2", 2.0)
    o = _osc(r)
    env = o["envelope"]
    assert np.nanmax(env[r.t > 0.5]) < 0.01 * o["level"]                  # < 2 % required; worst variant 0.03 %
    assert o["onset_s"] is None
    re, _ = _linearised_re(r, 1.0)
    assert re < -2.0, re                                                  # nominal -6.1 1/s
    assert abs(math.degrees(_at(r, "pinion", 2.0)) / 21.6 - 1) < 0.05     # thesis 21.6 deg
    assert abs(math.degrees(_at(r, "road_wheel_angle", 2.0)) / 0.68 - 1) < 0.3   # thesis 0.68 deg


# --------------------------------------------------------------------------- the test rig (thesis ch. 8)
def test_shudder_frequency_independent_of_pump_speed():
    """Fig 8.13: the shudder frequency does not change with the pump speed (14-20 Hz, 840-1200 rpm): at most 3 %."""
    f = []
    for rpm in (840.0, 1200.0):
        r = _run(KIN, "rate_4", 1.5, values={"pump.speed_rpm": rpm})
        f.append(dominant_frequency(r.t, r["boost_force"], (1.0, 1.5), (15.0, 30.0)).frequency_hz)
    assert max(f) / min(f) - 1 < 0.03, f


def test_hps_typical_literal_ratio_does_not_shudder_in_rate_3():
    """See the module docstring: with N = 1.04e-4 m/rad the rack crawls (friction-damped) and the twist stays tiny."""
    r = _run(TYP, "rate_3", 1.0)
    for sig in ("twist_angle", "boost_force"):
        assert not shudder(r.t, r[sig])["detected"], sig


@pytest.mark.slow
def test_ripple_sweep_peak_matches_coupled_root(capsys):
    """Thesis 4.3.2 cross-check made exact: the boost-ripple peak of the pump-speed sweep (time domain) lies within 2 %
    of a coupled root of the frequency-domain characteristic function of the same model."""
    assert main(["sweep-scenario", TYP, "--scenario", "torque_ramp", "--param", "pump.speed_rpm", "--range", "668:1146:13",
                 "--frequency", "pump.vanes*pump.speed_rpm/60", "--window", "1.2", "2.0", "--json"]) == 0
    sweep = json.loads(capsys.readouterr().out)
    pk = sweep["peak"]
    assert not pk["at_edge"], pk
    f_peak = pk.get("interpolated_hz", pk["ripple_hz"])
    assert main(["roots", TYP, "--re", "-200", "1", "--im", "600", "1300", "--json"]) == 0
    roots = json.loads(capsys.readouterr().out)["roots"]
    f_roots = [abs(z["im"]) / (2 * math.pi) for z in roots]
    assert f_roots
    assert min(abs(f / f_peak - 1) for f in f_roots) < 0.02, (f_peak, f_roots)
