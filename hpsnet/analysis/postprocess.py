"""Post-processing of time-domain signals: dominant frequency, shudder detection, ripple amplitude.

All functions take a time vector ``t`` (s, uniformly sampled -- as :func:`hpsnet.analysis.timedomain.integrate`
writes them) and a signal ``x`` of the same length, and know nothing about the model.

* :func:`dominant_frequency` -- linear detrend, Hann window, zero-padded FFT, the largest
  spectral peak (optionally in a band) refined by parabolic interpolation of the log-magnitude
  (exact for a Gaussian peak, < 1 % of a bin for the Hann main lobe); the amplitude is the
  window-corrected peak magnitude 2|X|/Σw.
* :func:`shudder` -- a *sustained* oscillation in a low-frequency band (default 10-40 Hz).
  Criterion: the signal is band-passed (4th-order Butterworth, zero-phase); its RMS envelope in
  sliding windows (default 0.1 s, ≥ 1 period of the band's lower edge), times √2 (the amplitude of
  a sine), must exceed ``rel_threshold`` × the signal level (its peak-to-peak range over the
  record, or ``abs_threshold`` if larger) continuously for at least ``min_duration`` (default
  0.25 s, ~5 cycles at 20 Hz) and must not have decayed below half its maximum at the end of
  the run (a decaying start-up transient is not shudder).  Why the false positives are excluded:
  the pump ripple (≥ 100 Hz) is attenuated by the band-pass ≥ 30 dB at 100 Hz (≥ 45 dB at
  150 Hz) relative to its own size, which is already a few % of the level; a slow ramp or
  step (content < 5 Hz) is attenuated ≥ 24 dB by the high-pass edge, and its linear part is
  removed before filtering.  ``onset_s`` is where the envelope first crosses the threshold in
  that run; ``frequency_hz`` the dominant frequency of the raw signal in the band over the run.
* :func:`ripple_amplitude` -- amplitude of the periodic component in a window by least squares
  (offset + linear trend + cos + sin at the frequency); without a given frequency the dominant
  one (FFT, optionally within a band) is taken and refined by minimising the fit residual.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hpsnet.core.errors import ModelError


class Peak(NamedTuple):
    frequency_hz: float
    amplitude: float


class Ripple(NamedTuple):
    amplitude: float
    frequency_hz: float
    phase: float          # of amplitude·sin(2πf(t − t0) + phase), t0 = window start
    mean: float           # the fitted offset at the window centre


# --------------------------------------------------------------------------- helpers
def _window(t, x, window, what="signal"):
    t = np.asarray(t, float).ravel()
    x = np.asarray(x, float).ravel()
    if t.shape != x.shape:
        raise ModelError(f"{what}: t and x differ in length ({t.size} vs {x.size})")
    if window is not None:
        t0, t1 = float(window[0]), float(window[1])
        if not t1 > t0:
            raise ModelError(f"{what}: the window [{t0:g}, {t1:g}] s is empty or reversed")
        m = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
        t, x = t[m], x[m]
    if t.size < 8:
        raise ModelError(f"{what}: too few samples ({t.size}) in the window"
                         + (f" [{window[0]:g}, {window[1]:g}] s" if window is not None else "")
                         + (f"; the signal covers [{np.min(t):g}, {np.max(t):g}] s" if t.size else ""))
    if not np.all(np.isfinite(x)):
        raise ModelError(f"{what}: the signal has non-finite samples in the window")
    dt = np.diff(t)
    h = float(np.median(dt))
    if not h > 0 or np.max(np.abs(dt - h)) > 1e-6 * h + 1e-12:
        raise ModelError(f"{what}: the samples are not uniformly spaced (dt from {dt.min():.3g} to {dt.max():.3g} s)")
    return t, x, h


def _detrend(t, x):
    tc = t - t.mean()
    den = float(np.dot(tc, tc))
    b = float(np.dot(tc, x - x.mean())) / den if den > 0 else 0.0
    return x - x.mean() - b * tc


def _spectrum(x, h, pad=8):
    n = x.size
    w = np.hanning(n + 2)[1:-1]          # no zero end points
    nfft = 1 << int(math.ceil(math.log2(max(pad * n, 64))))
    X = np.fft.rfft(x * w, nfft)
    f = np.fft.rfftfreq(nfft, h)
    mag = 2.0 * np.abs(X) / np.sum(w)
    return f, mag


def _band_mask(f, band, fs, what):
    if band is None:
        m = f > 0
    else:
        lo, hi = float(band[0]), float(band[1])
        if not (0 <= lo < hi):
            raise ModelError(f"{what}: the band [{lo:g}, {hi:g}] Hz is empty or reversed")
        if lo >= fs / 2:
            raise ModelError(f"{what}: the band [{lo:g}, {hi:g}] Hz is above the Nyquist frequency {fs / 2:g} Hz")
        m = (f >= lo) & (f <= hi) & (f > 0)
    return m


def dominant_frequency(t, x, window=None, band=None) -> Peak:
    """The dominant frequency [Hz] and its amplitude in ``window`` = (t0, t1) (default: all of it).

    ``band`` = (f_lo, f_hi) restricts the search.  Linear detrend, Hann window, FFT zero-padded
    to ≥ 8× the window, parabolic interpolation of the log-magnitude around the largest bin.
    """
    t, x, h = _window(t, x, window, "dominant_frequency")
    y = _detrend(t, x)
    f, mag = _spectrum(y, h)
    m = _band_mask(f, band, 1.0 / h, "dominant_frequency")
    idx = np.flatnonzero(m)
    if idx.size == 0:
        raise ModelError("dominant_frequency: no frequency resolved in the band (window too short?)")
    k = int(idx[np.argmax(mag[idx])])
    if mag[k] == 0:
        return Peak(0.0, 0.0)
    fk, ak = f[k], mag[k]
    if 0 < k < f.size - 1 and mag[k - 1] > 0 and mag[k + 1] > 0:
        a, b, c = np.log(mag[k - 1]), np.log(mag[k]), np.log(mag[k + 1])
        den = a - 2 * b + c
        if den < 0:
            d = 0.5 * (a - c) / den
            d = max(-0.5, min(0.5, d))
            fk = f[k] + d * (f[1] - f[0])
            ak = float(np.exp(b - 0.25 * (a - c) * d))
    return Peak(float(fk), float(ak))


def ripple_amplitude(t, x, window=None, frequency=None, band=None) -> Ripple:
    """Amplitude of the periodic component of ``x`` in ``window``.

    With ``frequency`` [Hz]: least-squares fit of offset + trend + a·cos + b·sin at it.
    Without: the dominant frequency (in ``band`` if given), refined by minimising the residual
    of that fit over the frequency (bounded scalar search within ±1 FFT bin).  Up to three other
    strong components of the residual (≥ 5 % of the ripple, more than half a bin away) are fitted
    along with it, so that a low-frequency oscillation (shudder) or a free mode ringing in a short
    window does not leak into the amplitude.  Components closer than about 1/(window length)
    cannot be separated: lengthen the window.
    """
    t, x, h = _window(t, x, window, "ripple_amplitude")
    sines = _SineFit(t, x, t[-1] - t[0] + h)
    if frequency is None:
        f0 = dominant_frequency(t, x, None, band).frequency_hz
        if f0 <= 0:
            return Ripple(0.0, 0.0, 0.0, float(np.mean(x)))
        freqs, fixed = [sines.refine([f0], 0)], False
    else:
        f0 = float(frequency)
        if not f0 > 0:
            raise ModelError(f"ripple_amplitude: the frequency must be > 0 Hz, got {f0:g}")
        freqs, fixed = [f0], True
    # other strong periodic components (e.g. a shudder under the ripple) are fitted along, so that
    # their leakage in a short window does not bias the amplitude; up to three, each refined
    for _ in range(3):
        _, c, r = sines.fit(freqs)
        main = math.hypot(c[2], c[3])
        try:
            other = dominant_frequency(t, r)
        except ModelError:
            break
        if other.amplitude < 0.05 * main or other.frequency_hz <= 0 or \
                any(abs(other.frequency_hz - f) < 0.5 / sines.tw for f in freqs):
            break
        freqs.append(other.frequency_hz)
        freqs[-1] = sines.refine(freqs, len(freqs) - 1)
        if not fixed:
            freqs[0] = sines.refine(freqs, 0)
    _, c, _ = sines.fit(freqs)
    return Ripple(float(math.hypot(c[2], c[3])), float(freqs[0]), float(math.atan2(c[2], c[3])), float(c[0]))


class _SineFit:
    """Least-squares fit of offset + trend + a cosine and a sine at each of some frequencies, over a window
    of length ``tw``."""

    def __init__(self, t, x, tw: float):
        self.t, self.x, self.tw = t, x, tw
        self.t0, self.tc = t[0], t - t.mean()

    def design(self, freqs):
        cols = [np.ones_like(self.t), self.tc]
        for fr in freqs:
            w = 2 * math.pi * fr
            cols += [np.cos(w * (self.t - self.t0)), np.sin(w * (self.t - self.t0))]
        return np.column_stack(cols)

    def fit(self, freqs):
        """(residual sum of squares, coefficients, residual)."""
        M = self.design(freqs)
        coef, *_ = np.linalg.lstsq(M, self.x, rcond=None)
        r = self.x - M @ coef
        return float(np.dot(r, r)), coef, r

    def refine(self, freqs, k: int) -> float:
        """``freqs[k]`` moved to the residual's minimum within one (unpadded) FFT bin (bounded scalar search)."""
        from scipy.optimize import minimize_scalar

        f0 = freqs[k]
        span = 1.0 / self.tw
        lo, hi = max(f0 - span, 0.5 * f0), f0 + span

        def cost(fr):
            ff = list(freqs)
            ff[k] = fr
            return self.fit(ff)[0]

        sol = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-7 * f0})
        return float(sol.x)


def _bandpass(x, fs, band, order=4):
    from scipy.signal import butter, sosfiltfilt

    lo, hi = float(band[0]), float(band[1])
    nyq = fs / 2
    if hi >= nyq:
        sos = butter(order, lo / nyq, btype="highpass", output="sos")
    else:
        sos = butter(order, [lo / nyq, hi / nyq], btype="bandpass", output="sos")
    padlen = min(x.size - 1, 3 * (2 * order + 1) * 10)
    return sosfiltfilt(sos, x, padlen=padlen)


def shudder(t, x, band=(10.0, 40.0), *, window=0.1, rel_threshold=0.03, abs_threshold=0.0, min_duration=0.25,
            t_ignore=0.05, span=None) -> dict:
    """Detect a sustained oscillation of ``x`` in ``band`` [Hz] (see the module docstring).

    Returns ``{detected, frequency_hz, onset_s, amplitude, threshold, level, max_band_amplitude}``;
    ``frequency_hz``/``onset_s``/``amplitude`` are None when nothing is detected.  ``span``:
    (t0, t1) to examine (default: all); the first ``t_ignore`` s of it are skipped (start-up).
    """
    t, x, h = _window(t, x, span, "shudder")
    fs = 1.0 / h
    lo, hi = float(band[0]), float(band[1])
    if not (0 < lo < hi):
        raise ModelError(f"shudder: the band [{lo:g}, {hi:g}] Hz is empty, reversed or starts at 0")
    if lo >= fs / 2:
        raise ModelError(f"shudder: the band starts above the Nyquist frequency {fs / 2:g} Hz")
    nw = max(int(round(window * fs)), 3)
    if nw > t.size:
        raise ModelError(f"shudder: the record ({t[-1] - t[0]:.3g} s) is shorter than the window ({window:g} s)")
    level = float(np.ptp(x))
    y = _bandpass(_detrend(t, x), fs, (lo, hi))
    # RMS envelope (centred moving average of y^2), as a sine amplitude
    c = np.concatenate([[0.0], np.cumsum(y * y)])
    ms = (c[nw:] - c[:-nw]) / nw
    env = np.full(t.size, np.nan)
    i0 = nw // 2
    env[i0:i0 + ms.size] = np.sqrt(2.0 * np.maximum(ms, 0.0))
    # ignore the start-up and the filter's end effects
    valid = np.isfinite(env) & (t >= t[0] + t_ignore)
    thr = max(rel_threshold * level, float(abs_threshold))
    out = {"detected": False, "frequency_hz": None, "onset_s": None, "amplitude": None, "threshold": thr, "level": level,
           "max_band_amplitude": float(np.nanmax(np.where(valid, env, np.nan))) if np.any(valid) else 0.0}
    if thr <= 0:
        return out
    above = valid & (env > thr)
    # runs of consecutive samples above the threshold
    d = np.diff(np.concatenate([[0], above.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    for s, e in zip(starts, ends):
        dur = t[e - 1] - t[s]
        if dur + h < min_duration:
            continue
        seg = env[s:e]
        if seg[-1] < 0.5 * np.max(seg):     # decayed: a transient, not a sustained oscillation
            continue
        # analyse the run extended by half a window on both sides (the envelope is centred)
        a0, a1 = t[max(s - i0, 0)], t[min(e - 1 + i0, t.size - 1)]
        pk = dominant_frequency(t, x, (a0, a1), (lo, hi))
        out.update(detected=True, frequency_hz=pk.frequency_hz, onset_s=float(t[s]), amplitude=float(np.max(seg)),
                   end_s=float(t[e - 1]))
        return out
    return out


# --------------------------------------------------------------------------- envelopes and their growth
def band_envelope(t, x, band=(15.0, 30.0), window=0.1) -> np.ndarray:
    """The amplitude envelope of ``x`` in ``band`` [Hz]: band-passed (as :func:`shudder`), RMS over
    centred windows of ``window`` s, times √2 (a sine's amplitude).  NaN where the window does not
    fit (the first and last half window)."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if t.size < 3:
        raise ModelError("band_envelope: the record has fewer than 3 samples")
    h = float(t[1] - t[0])
    fs = 1.0 / h
    y = _bandpass(_detrend(t, x), fs, band)
    nw = max(int(round(window * fs)), 3)
    env = np.full(t.size, np.nan)
    if nw > t.size:
        return env
    c = np.concatenate([[0.0], np.cumsum(y * y)])
    ms = (c[nw:] - c[:-nw]) / nw
    i0 = nw // 2
    env[i0:i0 + ms.size] = np.sqrt(2.0 * np.maximum(ms, 0.0))
    return env


def envelope_growth(t, env, span) -> float | None:
    """The growth rate [1/s] of an envelope over ``span`` = (t0, t1): the least-squares slope of
    log(env); None when fewer than 10 finite positive samples lie in the span."""
    t = np.asarray(t, float)
    env = np.asarray(env, float)
    m = (t >= span[0]) & (t <= span[1]) & np.isfinite(env) & (env > 0)
    if m.sum() < 10:
        return None
    return float(np.polyfit(t[m], np.log(env[m]), 1)[0])


def oscillation_onset(t, x, *, band=(15.0, 30.0), level_span=(1.0, 2.0), after=0.3, onset_fraction=0.05,
                      reach_fraction=0.10, window=0.1) -> dict:
    """How a band oscillation of ``x`` builds up, relative to the signal's level.

    ``level``: the median |x| over ``level_span``; ``onset_s``: where the band envelope
    (:func:`band_envelope`) first exceeds ``onset_fraction``·level after ``after`` s (the start
    excluded); ``reach_s``: the same for ``reach_fraction``; ``peak``: the envelope's maximum over
    ``level_span`` / level; ``start``: its maximum over [after, after + 0.2 s] / level;
    ``frequency_hz``: the dominant frequency in the band over ``level_span``.
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    env = band_envelope(t, x, band, window)
    m = (t >= level_span[0]) & (t <= level_span[1])
    if not m.any():
        raise ModelError(f"oscillation_onset: no samples in {level_span[0]:g}-{level_span[1]:g} s")
    level = float(np.median(np.abs(x[m])))

    def first(frac):
        i = np.flatnonzero((t > after) & np.isfinite(env) & (env > frac * level))
        return float(t[i[0]]) if i.size else None

    def emax(a, b):
        k = (t >= a) & (t <= b) & np.isfinite(env)
        return float(np.max(env[k])) / level if k.any() and level > 0 else float("nan")

    try:
        f = dominant_frequency(t, x, level_span, band).frequency_hz
    except ModelError:
        f = None
    return {"level": level, "onset_s": first(onset_fraction), "reach_s": first(reach_fraction),
            "peak": emax(*level_span), "start": emax(after, after + 0.2), "frequency_hz": f, "envelope": env}
