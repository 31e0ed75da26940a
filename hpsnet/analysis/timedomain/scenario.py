"""Scenarios: the ``[scenarios.NAME]`` tables of a model file, validated.

The reading lives in the model layer (:mod:`hpsnet.model.scenario`: the loader checks every
scenario of a file); this module is its time-domain name.  The keys are listed in
:mod:`hpsnet.analysis.timedomain`.
"""
from __future__ import annotations

from hpsnet.model.scenario import (DEFAULT_RTOL, DEFAULT_SAMPLE_RATE, METHODS, SCENARIO_KEYS, SOLVERS, Scenario,  # noqa: F401
                                   model_signals, read_scenario, scenario_model, scenario_names)

__all__ = ["DEFAULT_RTOL", "DEFAULT_SAMPLE_RATE", "METHODS", "SCENARIO_KEYS", "SOLVERS", "Scenario", "model_signals",
           "read_scenario", "scenario_model", "scenario_names"]
