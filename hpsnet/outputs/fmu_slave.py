"""The FMI 2.0 co-simulation slave that ``hpsnet fmu`` packs into an FMU (pythonfmu).

This file is the *template*: :mod:`hpsnet.outputs.fmu` copies it into the FMU's ``resources/`` as the
slave module (pythonfmu's ``slavemodule.txt`` names it) next to ``hpsnet_fmu.json`` (what the FMU
exposes) and ``model/`` (the model file, the files it extends and the table files it reads).  The
FMU's importer instantiates :class:`HpsnetSlave` with the path of those resources; the slave imports
hpsnet from the Python environment that runs it (pythonfmu FMUs run in a Python interpreter with
hpsnet installed) -- it never reads the user's model files.

What it does, per FMI call:

* ``fmi2Instantiate``: reads ``hpsnet_fmu.json`` and registers the variables -- the inputs (the
  named sources' values; causality input, variability continuous), the outputs (signals of
  ``hpsnet simulate``'s CSV; causality output) and the model's ``[parameters]`` (causality
  parameter, variability tunable, SI values: set before the initialisation, or between steps --
  e.g. a vehicle speed a co-simulation master changes as it drives).  Nothing is compiled yet (pythonfmu's builder
  instantiates the class too, to write modelDescription.xml).
* ``fmi2ExitInitializationMode``: compiles the model's time-domain system (the derivation cache,
  ``HPSNET_CACHE_DIR`` or ``~/.cache/hpsnet``; the builder warmed it), applies the parameters and the
  inputs' values and computes the initial state exactly as ``hpsnet simulate`` does (the scenario's
  ``start``: steady hydraulics with the mechanics at rest, ``initial``).
* ``fmi2DoStep(t, h)``: integrates [t, t + h] with the scenario's integrator
  (:func:`hpsnet.analysis.timedomain.integrate.advance_state`) -- hpsnet's RODAS4 on the banded fast path,
  compiled where numba is installed (:mod:`hpsnet.analysis.numerics.rodas_compiled`) as ``hpsnet simulate``
  picks its kernel, or scipy's Radau for an index-1 DAE -- with
  the inputs and the parameters held at the values set before the step (zero-order hold: a source's
  value is a parameter of the compiled system, constant over a communication step), the scenario's rtol and
  atol.  Then the outputs at t + h.  The integrator restarts at every communication point (the
  input may jump there).
"""
from __future__ import annotations

import json
import math
import os

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

#: the configuration file in the FMU's resources
CONFIG = "hpsnet_fmu.json"


class HpsnetSlave(Fmi2Slave):
    """An hpsnet model under a scenario as an FMI 2.0 co-simulation slave (see the module docstring)."""

    author = "hpsnet"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        with open(os.path.join(self.resources, CONFIG), encoding="utf-8") as fh:
            cfg = json.load(fh)
        self.cfg = cfg
        self.modelName = cfg["model_identifier"]
        self.description = cfg["description"]
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=cfg["stop_time"], step_size=cfg["step_size"])
        self.input_values = {v["fmi"]: float(v["start"]) for v in cfg["inputs"]}
        self.param_values = {v["fmi"]: float(v["start"]) for v in cfg["parameters"]}
        self.output_values = {v["fmi"]: 0.0 for v in cfg["outputs"]}
        for v in cfg["inputs"]:
            self.register_variable(Real(v["fmi"], causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description=v["description"], start=float(v["start"]),
                                        getter=self._getter(self.input_values, v["fmi"]),
                                        setter=self._setter(self.input_values, v["fmi"])), nested=False)
        for v in cfg["outputs"]:
            self.register_variable(Real(v["fmi"], causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        description=v["description"], getter=self._getter(self.output_values, v["fmi"])),
                                   nested=False)
        for v in cfg["parameters"]:
            self.register_variable(Real(v["fmi"], causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                                        description=v["description"], start=float(v["start"]),
                                        getter=self._getter(self.param_values, v["fmi"]),
                                        setter=self._setter(self.param_values, v["fmi"])), nested=False)
        self.start_time = 0.0
        self.tolerance = None
        self.sim = None

    def to_xml(self, model_options=None):
        """pythonfmu's modelDescription, with ``ModelStructure/InitialUnknowns`` listing the outputs
        (FMI 2.0: every output whose initial is calculated; their dependencies are not stated: all)."""
        from xml.etree.ElementTree import SubElement

        from xml.etree.ElementTree import Element

        root = super().to_xml(model_options or {})
        # the SI units of the variables (declared in UnitDefinitions, as FMI 2.0 requires)
        units = {v["fmi"]: v.get("unit") for v in self.cfg["inputs"] + self.cfg["outputs"] + self.cfg["parameters"]
                 if v.get("unit")}
        if units:
            for sv in root.iter("ScalarVariable"):
                real = sv.find("Real")
                if real is not None and sv.get("name") in units:
                    real.set("unit", units[sv.get("name")])
            defs = Element("UnitDefinitions")
            for u in sorted(set(units.values())):
                SubElement(defs, "Unit", attrib={"name": u})
            kids = list(root)
            at = next((i + 1 for i, c in enumerate(kids) if c.tag in ("ModelExchange", "CoSimulation")), 0)
            root.insert(at, defs)
        structure = root.find("ModelStructure")
        unknowns = [i + 1 for i, v in enumerate(self.vars.values()) if v.causality == Fmi2Causality.output]
        if structure is not None and unknowns and structure.find("InitialUnknowns") is None:
            node = SubElement(structure, "InitialUnknowns")
            for i in unknowns:
                SubElement(node, "Unknown", attrib={"index": str(i)})
        return root

    @staticmethod
    def _getter(store, key):
        return lambda: store[key]

    @staticmethod
    def _setter(store, key):
        def set_(value):
            store[key] = float(value)
        return set_

    # -------------------------------------------------------------------------------- FMI calls
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = float(start_time or 0.0)
        self.tolerance = float(tolerance) if tolerance is not None and tolerance > 0 else None

    def exit_initialization_mode(self):
        try:
            self.sim = _Simulation(self.resources, self.cfg, self.start_time, self.tolerance)
            self.sim.start(self._names_values())
            self._publish()
        except Exception as exc:  # noqa: BLE001 - reported through the FMU's logger, then fmi2Error
            self.log(f"hpsnet: initialisation failed: {exc}", Fmi2Status.error)
            raise

    def do_step(self, current_time, step_size):
        if self.sim is None:
            self.log("hpsnet: fmi2DoStep before the initialisation", Fmi2Status.error)
            return False
        try:
            self.sim.step(float(current_time), float(step_size), self._names_values())
        except Exception as exc:  # noqa: BLE001 - reported through the FMU's logger, then fmi2Error
            self.log(f"hpsnet: step from t = {current_time:.9g} s failed: {exc}", Fmi2Status.error)
            return False
        self._publish()
        return True

    def terminate(self):
        self.sim = None

    # -------------------------------------------------------------------------------- helpers
    def _names_values(self) -> dict:
        """The compiled system's parameter values now: the FMU parameters (tunable: a value set between
        steps holds from the next step on) and the inputs, by symbol name."""
        vals = {v["name"]: self.param_values[v["fmi"]] for v in self.cfg["parameters"]}
        vals.update({v["param"]: self.input_values[v["fmi"]] for v in self.cfg["inputs"]})
        return vals

    def _publish(self):
        for v, x in zip(self.cfg["outputs"], self.sim.outputs):
            self.output_values[v["fmi"]] = float(x)


class _Simulation:
    """The compiled system, its state and the integrator over communication steps."""

    def __init__(self, resources, cfg, start_time, tolerance=None):
        from hpsnet.analysis.timedomain import compiled

        self.ct = compiled(os.path.join(resources, cfg["model"]), cfg["scenario"])
        self.sc = self.ct.scenario
        if tolerance is not None:           # the importer's relative tolerance replaces the scenario's rtol
            self.sc.rtol = tolerance
        self.t = float(start_time)
        self.p_key = None
        self.prob = None
        self.outputs = []

    def _problem(self, values):
        """The numeric problem at these parameter values (rebuilt only when a value changed)."""
        key = tuple(sorted(values.items()))
        if key == self.p_key:
            return self.prob
        z = None if self.prob is None else self.prob.z.copy()
        prob = self.ct.problem(self.ct.param_vector(values))
        if z is not None:
            prob.z = z
        self.prob, self.p_key = prob, key
        return prob

    def start(self, values):
        import numpy as np

        from hpsnet.analysis.timedomain import initial_state, state_scales

        prob = self._problem(values)
        self.y = initial_state(prob, self.sc)
        scale = state_scales(self.ct, self.y)
        self.atol = np.full(self.y.size, self.sc.atol) if self.sc.atol is not None else self.sc.rtol * scale
        self._outputs()

    def step(self, t, h, values):
        import numpy as np

        from hpsnet.analysis.timedomain.integrate import advance_state

        prob = self._problem(values)
        if not (h > 0 and math.isfinite(h)):
            if h == 0:
                return
            raise ValueError(f"the communication step must be > 0, got {h!r}")
        if abs(t - self.t) > 1e-9 * max(1.0, abs(t)):
            raise ValueError(f"the step starts at t = {t:.9g} s, the FMU is at t = {self.t:.9g} s")
        y = advance_state(prob, self.sc, self.y, t, h, self.atol)    # the kernel as simulate picks it
        if not np.all(np.isfinite(y)):
            raise ValueError("a state became non-finite")
        self.y = y
        self.t = t + h
        self._outputs()

    def _outputs(self):
        import numpy as np

        prob = self.prob
        z = prob.solve_z(self.t, self.y) if prob.na else np.zeros(0)
        out = prob.outputs(np.array([self.t]), self.y[:, None], np.asarray(z, float).reshape(-1, 1))
        self.outputs = [float(v) for v in out[:, 0]]
