"""Time-domain simulation of the whole nonlinear network (SPEC §7, issue 4).

The parts, in the order a simulation uses them:

* :mod:`~hpsnet.analysis.timedomain.scenario` -- the ``[scenarios.NAME]`` tables (keys below),
  validated into a :class:`Scenario`;
* :mod:`~hpsnet.analysis.timedomain.signals` -- derived signals, expressions of states, ports,
  parameters and t (:func:`parse_signal`);
* :mod:`~hpsnet.analysis.timedomain.derive` -- the residuals of every component in symbols, the
  mechanical constraints eliminated, exact algebraic reductions, the form
  ``A·ẏ_d + b(t, y, z) = 0``, ``g(t, y, z) = 0`` (an explicit ODE, or an index-1 DAE):
  :class:`TimeSymbolic`;
* :mod:`~hpsnet.analysis.timedomain.compile` -- generated, cached right-hand side, sparse Jacobian
  blocks and outputs (:class:`CompiledTime`; :func:`compiled` from a model file);
* :mod:`~hpsnet.analysis.timedomain.problem` -- the numeric :class:`Problem` at one parameter
  vector (inner Newton for the algebraic unknowns) and its banded adapter for the
  Rosenbrock integrator (:class:`~hpsnet.analysis.timedomain.problem.FastODE`);
* :mod:`~hpsnet.analysis.timedomain.initial` -- the initial state (steady hydraulics) and the
  per-state scales of the default tolerances;
* :mod:`~hpsnet.analysis.timedomain.integrate` -- RODAS4 (:mod:`hpsnet.analysis.numerics.rosenbrock`, or
  compiled with the model's kernels by numba: :mod:`hpsnet.analysis.numerics.rodas_compiled`, the
  kernel chosen by :func:`~hpsnet.analysis.timedomain.integrate.choose_kernel`), the scipy solvers or
  RK4 over the scenario, sampled on a uniform grid (:func:`integrate`, :func:`simulate`);
* :mod:`~hpsnet.analysis.timedomain.result` -- the sampled :class:`Result`, its files and
  :class:`IntegrationError`;
* :mod:`~hpsnet.analysis.timedomain.sweep` -- a scenario rerun over values of a parameter, the
  ripple amplitude vs frequency (``hpsnet sweep-scenario``);
* :mod:`~hpsnet.analysis.timedomain.validate` -- the names of a scenario only the derivation decides
  (outputs, plot panels, initial states), checked by ``hpsnet check`` for every scenario and by the
  time-domain commands for theirs (the rest of a file is checked when it is loaded:
  :mod:`hpsnet.model.validate`).

The framework never names a component.

Scenarios (model file)
----------------------
``[scenarios.NAME]`` keys::

    t_end       = 2.0                          # s, > 0 (required)
    description = "..."
    set         = { "pump.speed_rpm" = "1200 rpm", "driver.tau" = "ramp(0, 0.8, 2, 4)",
                    "K_B" = "100 N*m/rad" }    # component.param or model parameter:
                                               # a quantity, a number (SI) or an expression of t
    outputs     = ["rack", "twist_angle"]      # columns of the result (default: all)
    rtol = 1e-5 ; atol = 1e-9                  # atol: one number for every state (default: rtol x per-state scales)
    sample_rate = 20000                        # Hz, output grid
    method      = "Rodas"                      # Rodas (default) | Radau | BDF | LSODA
    max_step    = 1e-3                         # s (default: none)
    start       = "steady"                     # "steady": hydraulic states at their steady state at t = 0
                                               # with the mechanics at rest; "rest": every state zero
    initial     = { "rack" = 0.001, "rack.v" = 0.0 }   # initial values of named states
    plot        = [["steering_wheel", "pinion"], ["twist_angle"]]   # panels of --plot
    signals     = { name = "expression" }      # derived signals (see hpsnet.analysis.timedomain.signals)

    [scenarios.NAME.replace.driver]            # swap a component for this scenario (same ports):
    type  = "rotational.SpeedSource"           # e.g. the driver's torque source for a speed input
    omega = "3"

Derived signals are ``[analysis.signals]`` (model-wide) and ``[scenarios.NAME.signals]``
(adding to / replacing them); the names usable in them are listed in
:mod:`hpsnet.analysis.timedomain.signals`.
"""
from __future__ import annotations

from .compile import CompiledTime, compile_time, compiled, scenario_model
from .derive import TimeSymbolic, derive, drop_delta
from .initial import initial_state, state_scales, steady_hydraulics
from .integrate import integrate, simulate
from .problem import FastODE, InnerFailure, Problem
from .result import IntegrationError, Result, partial_path
from .scenario import DEFAULT_RTOL, DEFAULT_SAMPLE_RATE, METHODS, SCENARIO_KEYS, SOLVERS, Scenario, read_scenario, scenario_names
from .signals import parse_signal

__all__ = [
    "CompiledTime", "DEFAULT_RTOL", "DEFAULT_SAMPLE_RATE", "FastODE", "InnerFailure", "IntegrationError", "METHODS",
    "Problem", "Result", "SCENARIO_KEYS", "SOLVERS", "Scenario", "TimeSymbolic", "compile_time", "compiled", "scenario_model",
    "derive", "drop_delta", "initial_state", "integrate", "parse_signal", "partial_path", "read_scenario",
    "scenario_names", "simulate", "state_scales", "steady_hydraulics",
]
