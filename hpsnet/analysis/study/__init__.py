"""Studies at scale: tolerance Monte Carlo and global sensitivity (issue 10).

One file and one command::

    hpsnet study STUDY.toml [--workers N | --scheduler tcp://HOST:PORT] [--out DIR] [--resume]
                            [--json] [--plot PATH.png] [--quiet]

The study file (a contract)
---------------------------
::

    [study]
    model = "../models/hps_typical.toml"   # relative to the study file
    analysis = "modal"                      # modal | roots | simulate
    method = "monte_carlo"                  # monte_carlo | latin_hypercube | sobol | morris | grid
    samples = 256                           # sobol/morris: SALib's base N; grid: points per axis
    seed = 1                                # default 0
    # optional: chunk = N (samples per result chunk), second_order = true (sobol), levels = 4 (morris)
    [study.vary]                            # [parameters] names or component.param (quote "a.b" or write a.b)
    K_B  = { uniform = ["85 N*m/rad", "105 N*m/rad"] }
    J_SW = { normal = ["0.03 kg*m^2", "0.003 kg*m^2"] }   # mean, standard deviation (truncate = true: cut at the bound)
    C_TT = { tolerance = "5 %" }                          # uniform +-5 % about the analysis's nominal value
    [study.roots]                           # analysis = "roots": the window, as for `hpsnet roots`
    re = [-200, 1]
    im = [1, 3500]
    # optional: form = "network" (or a plugin's form), subsystem = "coupled" | "hydraulic",
    #           inputs = { twist = "0.5 deg" } (operating inputs), reduce = "NAME"
    [study.simulate]                        # analysis = "simulate"
    scenario = "rate_3"
    metrics = ["shudder", "max:twist_angle", "final:road_wheel_angle"]   # also "onset:boost_force"
    # optional: t_end, shudder_signal = "boost_force", shudder_band = [10, 40] (Hz),
    #           growth_window = [T0, T1] (s; default the second half of the run)

Values are quantities in the parameter's dimension or bare SI numbers.  A name is a model
symbol: a ``[parameters]`` name (bound to a component parameter or not: a load amplitude only an
expression uses can be varied), ``component.param`` for a literal (``component.param`` of a
parameter bound to a ``[parameters]`` name is that name), or ``fluid.property``.  Metrics (simulate): ``shudder`` (or
``shudder:SIGNAL``) gives ``shudder_detected`` (1/0), ``shudder_frequency_hz``, ``shudder_growth``,
``shudder_onset_s``; ``onset:SIGNAL`` gives ``SIGNAL_onset_s``, ``SIGNAL_reach_s``, ``SIGNAL_peak``,
``SIGNAL_start``, ``SIGNAL_frequency_hz``, ``SIGNAL_level`` (:func:`hpsnet.analysis.postprocess.oscillation_onset`
with its defaults, in ``shudder_band`` if the file gives one, else 15-30 Hz); ``max:SIGNAL``, ``min:``,
``mean:``, ``final:`` give ``max_SIGNAL`` ...; with a window of t, ``max:SIGNAL@T0:T1`` gives
``max_SIGNAL_T0_T1``.  ``shudder_growth`` is the growth rate [1/s] of the oscillation in the shudder
band: the least-squares slope of the logarithm of the band envelope of :func:`hpsnet.analysis.postprocess.shudder`
over ``growth_window`` (:func:`hpsnet.analysis.postprocess.envelope_growth` of
:func:`hpsnet.analysis.postprocess.band_envelope`).

Outputs (a contract)
--------------------
``DIR/samples.csv`` (DIR: ``--out``, default ``./STEM.study``): one row per sample in sample order --
``sample``, one column per varied parameter (named as in ``[study.vary]``, SI), ``status``
(``ok``/``failed``), ``message``, then the outputs: modal ``f1 … fN`` (the ascending natural
frequencies of the non-rigid modes, Hz); roots ``count`` and ``rK_re``, ``rK_im`` for each root K of
the nominal model (ascending Im), the sample's root matched by an assignment; simulate one column
per metric.  Floats are written as Python's shortest exact repr; an empty cell is "no value".

``DIR/summary.json``: ``"outputs"`` ``{OUTPUT: {mean, std, q05, q50, q95, failed_fraction, n}}``;
for sobol ``"sensitivity"`` ``{OUTPUT: {PARAM: {S1, S1_conf, ST, ST_conf}}}`` (SALib), for morris
``{OUTPUT: {PARAM: {mu_star, sigma}}}`` (SALib), else ``"influence"`` (Spearman ρ); ``"nominal"``,
``"study"`` and ``"complete"`` besides (:mod:`hpsnet.analysis.study.summary`).  ``--json`` prints the summary
with ``samples``, ``completed``, ``failed``, ``workers`` and ``wall_s`` added.

Execution
---------
* The sample matrix is generated up front from the file and its seed (:mod:`~hpsnet.analysis.study.sampling`);
  a sample's result depends on its values only, so ``samples.csv`` is byte-identical whatever ran it
  (1 or N local workers, in-process, or dask workers).
* A local process pool by default (``--workers``, the CPU count), or ``--scheduler`` on an existing
  dask.distributed cluster (:mod:`~hpsnet.analysis.study.execute`).  Each worker builds the evaluator -- the
  model's compiled forms, pickled as their generated source -- once (:mod:`~hpsnet.analysis.study.worker`).
* A failing sample is ``failed`` with its message; the study goes on.  A killed local worker breaks the
  pool: the chunks not returned are resubmitted to a fresh one; dask reruns a lost worker's tasks.
* Results are written in atomic, order-independent chunks (:mod:`~hpsnet.analysis.study.store`); Ctrl-C or
  SIGTERM leaves DIR consistent (a partial ``samples.csv``, ``"complete": false``), ``--resume``
  finishes it without recomputing or duplicating; a changed study file (or model) is refused.
* A tqdm progress bar (rate, ETA) on stderr, off with ``--quiet`` and ``--json``; ``--plot``
  (:mod:`~hpsnet.outputs.study_plots`).

Modules: :mod:`~hpsnet.analysis.study.spec` (the file), :mod:`~hpsnet.analysis.study.sampling`,
:mod:`~hpsnet.analysis.study.analyses` (what a sample computes), :mod:`~hpsnet.analysis.study.worker`,
:mod:`~hpsnet.analysis.study.execute`, :mod:`~hpsnet.analysis.study.store`, :mod:`~hpsnet.analysis.study.summary`,
:mod:`~hpsnet.outputs.study_plots`, :mod:`~hpsnet.analysis.study.run` (:func:`run_study`), :mod:`~hpsnet.analysis.study.bench`
(``hpsnet bench``'s ``study`` block), :mod:`~hpsnet.analysis.study.cluster` (a throw-away dask cluster on
127.0.0.1 for tests and benchmarks).
"""
from __future__ import annotations

from .run import StudyInterrupted, StudyRun, prepare, run_study
from .spec import Study, load_study

__all__ = ["Study", "StudyInterrupted", "StudyRun", "load_study", "prepare", "run_study"]
