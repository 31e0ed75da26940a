"""Post-processing on synthetic signals with known answers (hpsnet.analysis.postprocess)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hpsnet.core.errors import ModelError
from hpsnet.analysis.postprocess import dominant_frequency, ripple_amplitude, shudder

FS = 20000.0


def _t(t_end=2.0, fs=FS):
    return np.arange(int(round(t_end * fs)) + 1) / fs


def test_dominant_frequency_sine_ramp_noise():
    rng = np.random.default_rng(1)
    t = _t(1.0)
    x = 0.7 * np.sin(2 * np.pi * 21.3 * t + 0.4) + 5.0 * t + 2.0 + 0.05 * rng.standard_normal(t.size)
    pk = dominant_frequency(t, x, window=(0.2, 1.0))
    assert pk.frequency_hz == pytest.approx(21.3, rel=2e-3)
    assert pk.amplitude == pytest.approx(0.7, rel=0.02)
    # a band excludes the big component: the small 150 Hz one is found
    x2 = x + 0.03 * np.sin(2 * np.pi * 153.7 * t)
    pk2 = dominant_frequency(t, x2, window=(0.2, 1.0), band=(100, 400))
    assert pk2.frequency_hz == pytest.approx(153.7, rel=1e-3)
    assert pk2.amplitude == pytest.approx(0.03, rel=0.1)


def test_ripple_amplitude_given_and_found():
    t = _t(2.0)
    x = 300 + 40 * t + 12.5 * np.sin(2 * np.pi * 154.38 * t + 1.0) + 1.0 * np.sin(2 * np.pi * 20 * t)
    r = ripple_amplitude(t, x, (1.6, 1.7), frequency=154.38)
    assert r.amplitude == pytest.approx(12.5, rel=0.02)
    r2 = ripple_amplitude(t, x, (1.6, 1.7))
    assert r2.frequency_hz == pytest.approx(154.38, rel=1e-3)
    assert r2.amplitude == pytest.approx(12.5, rel=0.02)
    # pure sine: essentially exact
    x3 = 3.0 * np.sin(2 * np.pi * 130.0 * t + 0.2)
    r3 = ripple_amplitude(t, x3, (1.6, 1.7))
    assert r3.amplitude == pytest.approx(3.0, rel=1e-5)
    assert r3.frequency_hz == pytest.approx(130.0, rel=1e-6)


def _growing(t, t0, f=21.0, amp=0.02, tau=0.03):
    env = np.where(t > t0, 1 - np.exp(-np.clip(t - t0, 0, None) / tau), 0.0)
    return amp * env * np.sin(2 * np.pi * f * (t - t0))


def test_shudder_growing_oscillation_onset_and_frequency():
    t = _t(2.0)
    base = np.deg2rad(1.3) * (1 - np.exp(-t / 0.1))            # twist-like rise, ~0.0227 rad
    x = base + _growing(t, 0.8, f=21.0, amp=0.003)
    res = shudder(t, x)
    assert res["detected"]
    assert res["frequency_hz"] == pytest.approx(21.0, rel=0.01)
    assert 0.75 <= res["onset_s"] <= 0.9
    assert res["amplitude"] == pytest.approx(0.003, rel=0.1)
    # starting later -> detected later
    res2 = shudder(t, base + _growing(t, 1.2, f=21.0, amp=0.003))
    assert res2["detected"] and res2["onset_s"] > res["onset_s"] + 0.3


def test_no_shudder_ramp_and_ripple():
    t = _t(2.0)
    ramp = 290 * np.clip(t / 0.8, 0, 1) + 20 * t          # boost-force-like ramp with a kink
    ripple = 8.0 * np.sin(2 * np.pi * 120.0 * t)           # pump ripple, ~3 % of the level
    res = shudder(t, ramp + ripple)
    assert not res["detected"], res
    assert res["frequency_hz"] is None and res["onset_s"] is None
    # a slow oscillation (2 Hz) is not in the band either
    assert not shudder(t, ramp + 30 * np.sin(2 * np.pi * 2 * t))["detected"]
    # a decaying start-up transient at 20 Hz is not sustained
    tr = 20 * np.exp(-t / 0.05) * np.sin(2 * np.pi * 20 * t)
    assert not shudder(t, ramp + ripple + tr)["detected"]


def test_shudder_superposed_on_ripple():
    t = _t(2.0)
    x = 290 * np.clip(t / 0.8, 0, 1) + 8.0 * np.sin(2 * np.pi * 150.0 * t) + _growing(t, 0.5, f=21.7, amp=25.0)
    res = shudder(t, x)
    assert res["detected"]
    assert res["frequency_hz"] == pytest.approx(21.7, rel=0.01)
    assert 0.45 <= res["onset_s"] <= 0.6
    # the ripple is still measurable in a window
    r = ripple_amplitude(t, x, (1.6, 1.7), band=(100, 400))
    assert r.frequency_hz == pytest.approx(150.0, rel=2e-3)
    assert r.amplitude == pytest.approx(8.0, rel=0.05)


def test_bad_input():
    t = _t(0.5)
    x = np.sin(t)
    with pytest.raises(ModelError, match="window"):
        dominant_frequency(t, x, window=(0.4, 0.3))
    with pytest.raises(ModelError, match="too few samples"):
        ripple_amplitude(t, x, (3.0, 4.0))
    with pytest.raises(ModelError, match="uniformly"):
        dominant_frequency(np.r_[t[:10], t[12:]], np.r_[x[:10], x[12:]])
    with pytest.raises(ModelError, match="band"):
        shudder(t, x, band=(40, 10))
