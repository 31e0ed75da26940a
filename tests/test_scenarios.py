"""Time-domain scenarios of the thesis (4.3, Figs 4.12-4.18) on the calibrated models (issue 4, "What it must show").

hps_kinematic (kinematic rack ratio 5.96e-3 m/rad; friction, the tyres' bristle ground contact and the valve area curves
chosen for Figs 4.12-4.14, provenance in the model file and the README, "Time domain"; the steering-wheel speed reaches its
rate in 0.1 s):
* rate_0p2 -- no sustained oscillation: the rack moves at 1.2 mm/s, inside the tanh friction's viscous region
  (beta*F0*sech^2(beta*v) ~ 2e5 N*s/m), and the twist stays far below the onset;
* rate_3 / rate_4 -- shudder: the tyres' scrub torque builds up with the steered angle (ground = "bristle"), so the twist
  grows and crosses the stability map's onset (1.44 deg) -- at 0.65 s for 3 rad/s, 0.27 s for 4 rad/s -- after which the
  valve loop drives the ~21 Hz pinion mode unstable (slowly: growth <= 0.5 1/s).  The frequency is the model's own:
  within 5 % of the linearised mode at the onset, and between the two undamped ~20 Hz mechanical modes (pinion 19.9 Hz,
  tyre twist 22.6 Hz) of ``hpsnet modal``.  The oscillation's envelope passes 15 N (5 % of the ~300 N boost) at 0.96 s
  and 0.53 s (thesis: from ~1.0 s and ~0.5 s); rate_3 is the later at every threshold from 10 to 20 N.

hps_typical (literal ratio 1.04e-4 m/rad) does not shudder in rate_3: a pinion turn moves the rack only 0.65 mm, so at
3 rad/s the rack crawls at 0.31 mm/s -- inside the tanh region of the rack friction (beta*v = 0.3, viscous slope
~beta*F0 = 5e4 N*s/m), which damps the pinion mode -- and the manual force K_B*twist/N (~16 kN per degree of twist)
moves the rack with a twist that stays below ~0.45 deg, where the valve's pressure gain is small (in the model run:
max twist 0.41 deg, max boost 57 N over 1 s).  The rack hardly moves, nothing shudders.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hpsnet import timedomain as td
from hpsnet.cli import main
from hpsnet.linearise import stability_map
from hpsnet.modal import analyse
from hpsnet.postprocess import shudder
from hpsnet.system import mechanical

MODELS = Path(__file__).resolve().parents[1] / "models"
KIN = str(MODELS / "hps_kinematic.toml")
TYP = str(MODELS / "hps_typical.toml")


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("HPSNET_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


_RUNS: dict = {}


def _run(path, scen, t_end):
    key = (path, scen, t_end)
    if key not in _RUNS:
        r = td.simulate(path, scen, t_end=t_end)
        assert r.complete
        _RUNS[key] = r
    return _RUNS[key]


def _at(r, name, t):
    return float(np.interp(t, r.t, r[name]))


@pytest.fixture(scope="module")
def modal_pair():
    """The two undamped ~20 Hz modes of the mechanical subsystem (pinion, tyre twist) of hps_kinematic."""
    cm = mechanical(KIN, use_cache=False)
    M, C, K = cm.matrices()
    f = analyse(M, C, K, cm.dofs).frequencies_hz
    near = sorted(x for x in f if 15.0 < x < 30.0)
    assert len(near) == 2
    return near


@pytest.fixture(scope="module")
def onset3():
    return stability_map(KIN, twist_max="2.4deg", points=25, sliding=3.0)["onset"]


def _check_shudder(r, onset, modal_pair):
    s = shudder(r.t, r["boost_force"])
    assert s["detected"], s
    f = s["frequency_hz"]
    assert abs(f / onset["frequency_hz"] - 1) < 0.05, (f, onset)
    lo, hi = modal_pair
    assert 0.95 * lo < f < 1.05 * hi, (f, modal_pair)
    return s


# --------------------------------------------------------------------------- default (fast) run
def test_stability_map_predicts_onset_between_the_rates(onset3):
    """The sliding map's onset lies between rate_0p2's plateau twist (1.3 deg) and rate_3's (1.5 deg)."""
    assert onset3 is not None
    assert 1.3 < onset3["twist_deg"] < 1.55
    assert 19.0 < onset3["frequency_hz"] < 23.0


def test_rate_0p2_no_shudder(onset3):
    r = _run(KIN, "rate_0p2", 1.2)
    for sig in ("twist_angle", "boost_force"):
        assert not shudder(r.t, r[sig])["detected"], sig
    assert shudder(r.t, r["boost_force"])["max_band_amplitude"] < 5.0          # N (rate_3: > 15 N)
    # the twist rises as the load builds, but stays well below the onset (thesis: 1.1 -> 1.3 deg, see the README)
    tw = np.degrees(r["twist_angle"])
    assert 0.3 < math.degrees(_at(r, "twist_angle", 0.8)) < 1.0
    assert np.max(tw) < onset3["twist_deg"] - 0.4


def test_rate_3_shudders_at_the_model_mode(onset3, modal_pair):
    r = _run(KIN, "rate_3", 1.2)
    _check_shudder(r, onset3, modal_pair)
    assert 1.0 < math.degrees(_at(r, "twist_angle", 0.2)) < 1.6     # thesis 1.5 deg (model 1.17 deg)


def test_rate_4_shudders_at_the_model_mode(modal_pair):
    r = _run(KIN, "rate_4", 1.2)
    onset4 = stability_map(KIN, twist_max="2.4deg", points=25, sliding=4.0)["onset"]
    _check_shudder(r, onset4, modal_pair)


def _crossing(r, twist_deg):
    """First time the twist, averaged over 50 ms (the ~21 Hz oscillation removed), exceeds ``twist_deg``."""
    tw = np.degrees(r["twist_angle"])
    k = int(round(0.05 / (r.t[1] - r.t[0])))
    sm = np.convolve(tw, np.ones(k) / k, mode="same")
    i = np.flatnonzero((sm > twist_deg) & (r.t > 0.05))
    return float(r.t[i[0]]) if i.size else None


def _onset(r, amplitude):
    s = shudder(r.t, r["boost_force"], rel_threshold=0.0, abs_threshold=amplitude)
    assert s["detected"], s
    return s["onset_s"]


def test_rate_3_onset_later_than_rate_4(onset3):
    """Thesis 4.3.1: rate_3 shudders from ~1.0 s, rate_4 from ~0.5 s, "because the 4 rad/s input generates the high twist
    angle degree quicker".  Predicted: the twist crosses the map's onset later at 3 rad/s; observed: the oscillation's
    envelope passes the same amplitude later (over these 1.2 s records: 12 N, 4 % of the boost)."""
    onset4 = stability_map(KIN, twist_max="2.4deg", points=25, sliding=4.0)["onset"]
    r3, r4 = _run(KIN, "rate_3", 1.2), _run(KIN, "rate_4", 1.2)
    c3, c4 = _crossing(r3, onset3["twist_deg"]), _crossing(r4, onset4["twist_deg"])
    assert c3 is not None and c4 is not None
    assert c3 > c4 + 0.2, (c3, c4)                                    # model: 0.65 s, 0.27 s
    assert _onset(r3, 12.0) > _onset(r4, 12.0) + 0.15                 # model: 0.36 s, 0.12 s


def test_hps_typical_literal_ratio_does_not_shudder_in_rate_3():
    """See the module docstring: with N = 1.04e-4 m/rad the rack crawls (friction-damped) and the twist stays tiny."""
    r = _run(TYP, "rate_3", 1.0)
    for sig in ("twist_angle", "boost_force"):
        assert not shudder(r.t, r[sig])["detected"], sig


# --------------------------------------------------------------------------- slow: full 2 s runs, ripple sweep
@pytest.mark.slow
def test_full_rate_0p2():
    r = _run(KIN, "rate_0p2", 2.0)
    for sig in ("twist_angle", "boost_force"):
        assert not shudder(r.t, r[sig])["detected"], sig
    assert abs(math.degrees(_at(r, "pinion", 2.0)) / 21.6 - 1) < 0.05
    assert abs(math.degrees(_at(r, "road_wheel_angle", 2.0)) / 0.68 - 1) < 0.2
    assert 0.8 < math.degrees(_at(r, "twist_angle", 2.0)) < 1.3       # thesis 1.3 deg at 0.8 s and on (model 0.96 deg)


@pytest.mark.slow
def test_full_onset_times_match_the_thesis():
    """Over the full 2 s: the envelope passes 15 N (5 % of the ~300 N boost) at 0.96 s / 0.53 s (thesis ~1.0 / ~0.5 s);
    rate_3 is the later at every amplitude from 10 to 20 N."""
    r3, r4 = _run(KIN, "rate_3", 2.0), _run(KIN, "rate_4", 2.0)
    assert abs(_onset(r3, 15.0) - 1.0) < 0.2 and abs(_onset(r4, 15.0) - 0.5) < 0.2
    for a in (10.0, 12.0, 15.0, 18.0, 20.0):
        assert _onset(r3, a) > _onset(r4, a), a
    assert shudder(r3.t, r3["boost_force"], span=(0.2, 0.6))["max_band_amplitude"] < \
        shudder(r3.t, r3["boost_force"], span=(1.5, 2.0))["max_band_amplitude"]       # it grows after the crossing


@pytest.mark.slow
@pytest.mark.parametrize("scen", ["rate_3", "rate_4"])
def test_full_fast_rates(scen, modal_pair):
    r = _run(KIN, scen, 2.0)
    onset = stability_map(KIN, twist_max="2.4deg", points=25, sliding=float(scen[-1]))["onset"]
    _check_shudder(r, onset, modal_pair)
    if scen == "rate_3":
        assert abs(math.degrees(_at(r, "road_wheel_angle", 2.0)) / 14.9 - 1) < 0.2     # model 12.7 deg


@pytest.mark.slow
def test_full_torque_ramp_runs():
    """Runs to the end; the thesis's 0.86 MPa hold is not reproduced (the steering runs away, see REPORT)."""
    r = _run(KIN, "torque_ramp", 2.0)
    assert np.all(np.isfinite(r["cylinder_pressure"]))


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
