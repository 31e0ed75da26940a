"""``hpsnet bench --scaling``: how the cold derivation grows with the size of a model (issue 23).

Two families of generated layouts (model files written to a temporary directory; no Python of the
library is involved beyond what any model file uses):

* :func:`chain_model` -- a chain of N rotational inertias on springs with parallel dampers, fixed at
  one end (N DOFs, 3N parameters: the parameter derivatives of M, C, K are 3N matrices of N × N with
  O(N) non-zeros between them);
* :func:`pipes_model` -- a pump feeding N hydraulic pipes in series into an orifice to the tank.

Keys (``--json``, under ``derive``), each the best of two interleaved runs, every run a fresh
``hpsnet`` process with an empty cache directory (interpreter start, imports, loading, the whole
derivation and the analysis; ``OPENBLAS_NUM_THREADS=1`` in the child, since on a shared 2-core
machine OpenBLAS's threads can turn a 0.3 s ``eig`` of the 320 × 320 state matrix into seconds,
which is no derivation cost):

* ``chain_20_s`` / ``chain_160_s``: cold ``hpsnet modal CHAIN --json``; ``chain_160_over_20`` their ratio
  (8× the size; target ≤ 5, 50× before the sparse generation);
* ``pipes_4_s`` / ``pipes_20_s``: cold ``hpsnet roots PIPES --re -1000 1 --im 1 10000 --json``;
  ``pipes_20_over_4`` their ratio (target ≤ 5).

Opt-in (``--scaling``) because the cold runs take one to two minutes; ``python -m hpsnet.cli.bench_derive``
runs this part alone.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOTS_WINDOW = ("--re", "-1000", "1", "--im", "1", "10000")


def chain_model(n: int, damped: bool = True) -> str:
    """TOML of a fixed-free chain ground -k1- J1 -k2- J2 ... -kn- Jn (distinct values: J_i = 0.01 + 1e-4·i
    kg·m², k_i = 1000 + 10·i N·m/rad, d_i = 0.1 + 1e-3·i N·m·s/rad when ``damped``)."""
    out = ['[model]', f'name = "chain{n}"', '', '[components.ground]', 'type = "rotational.Fixed"']
    for i in range(1, n + 1):
        out += ['', f'[components.k{i}]', 'type = "rotational.Spring"', f'k = "{1000 + 10 * i} N*m/rad"']
        if damped:
            out.append(f'd = "{0.1 + 0.001 * i:.4g} N*m*s/rad"')
        out += ['', f'[components.J{i}]', 'type = "rotational.Inertia"', f'J = "{0.01 + 0.0001 * i:.4g} kg*m^2"']
    out += ['', '[[connections]]', 'ports = ["ground.flange", "k1.a"]']
    for i in range(1, n + 1):
        ports = [f'"k{i}.b"', f'"J{i}.flange"'] + ([f'"k{i + 1}.a"'] if i < n else [])
        out += ['', '[[connections]]', f'ports = [{", ".join(ports)}]']
    return "\n".join(out) + "\n"


def pipes_model(n: int, length: float = 0.1, radius=lambda i: 0.004 + 1e-5 * i, n_segments: int | None = None) -> str:
    """TOML of a pump -> n pipes in series (``length`` each, inner radius ``radius(i)``) -> orifice -> tank."""
    out = ['[model]', f'name = "pipes{n}"', '', '[fluid]', 'density = "870 kg/m^3"', 'bulk_modulus = "1.5e9 Pa"',
           'kinematic_viscosity = "3e-5 m^2/s"', '', '[components.pump]', 'type = "hydraulic.Pump"', 'flow = "1.3e-4 m^3/s"']
    for i in range(1, n + 1):
        out += ['', f'[components.pipe{i}]', 'type = "hydraulic.Pipe"', f'length = "{length:.12g} m"',
                f'inner_radius = "{radius(i):.12g} m"', 'wall_thickness = "0.002 m"', 'wall_modulus = "2.1e11 Pa"']
        if n_segments is not None:
            out.append(f"n_segments = {n_segments}")
    out += ['', '[components.orifice]', 'type = "hydraulic.Orifice"', 'area = "4e-6 m^2"', '',
            '[components.tank]', 'type = "hydraulic.Tank"']
    conns = [("pump.out", "pipe1.a")] + [(f"pipe{i}.b", f"pipe{i + 1}.a") for i in range(1, n)] + \
        [(f"pipe{n}.b", "orifice.a"), ("orifice.b", "tank.port")]
    for a, b in conns:
        out += ['', '[[connections]]', f'ports = ["{a}", "{b}"]']
    return "\n".join(out) + "\n"


def _cold(args: list[str], tmp: Path, tag: str) -> float:
    """Wall time of a fresh ``hpsnet ARGS`` process with an empty cache directory of its own."""
    env = dict(os.environ, HPSNET_CACHE_DIR=str(tmp / f"cache-{tag}-{time.monotonic_ns()}"), OPENBLAS_NUM_THREADS="1")
    env.pop("HPSNET_NO_CACHE", None)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hpsnet.cli.app", *args], capture_output=True, text=True, env=env, check=True)
    return time.perf_counter() - t0


def _pair(small: list[str], large: list[str], tmp: Path, say, what: str) -> tuple[float, float]:
    """Best of two interleaved cold runs of each (small, large, small, large)."""
    s, b = [], []
    for k in range(2):
        say(f"{what}: cold run {k + 1} of 2 (small)")
        s.append(_cold(small, tmp, "s"))
        say(f"{what}: cold run {k + 1} of 2 (large)")
        b.append(_cold(large, tmp, "l"))
    return min(s), min(b)


def scaling(say=lambda m: None) -> dict:
    """The growth figures (module docstring)."""
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        files = {}
        for name, text in (("chain20", chain_model(20)), ("chain160", chain_model(160)),
                           ("pipes4", pipes_model(4)), ("pipes20", pipes_model(20))):
            files[name] = tmp / f"{name}.toml"
            files[name].write_text(text)
        c20, c160 = _pair(["modal", str(files["chain20"]), "--json"], ["modal", str(files["chain160"]), "--json"],
                          tmp, say, "derive: chains of 20 and 160 DOFs")
        p4, p20 = _pair(["roots", str(files["pipes4"]), *ROOTS_WINDOW, "--json"],
                        ["roots", str(files["pipes20"]), *ROOTS_WINDOW, "--json"], tmp, say, "derive: 4 and 20 pipes in series")
    return {"chain_20_s": c20, "chain_160_s": c160, "chain_160_over_20": c160 / c20,
            "pipes_4_s": p4, "pipes_20_s": p20, "pipes_20_over_4": p20 / p4}


def bench(res: dict, model, repeat: int, say) -> None:
    """The ``hpsnet bench --scaling`` hook: the figures go into ``res["derive"]`` with a table row each."""
    sc = scaling(say)
    res.setdefault("derive", {}).update(sc)
    res.setdefault("_rows", []).extend([
        ["derive: cold modal, chain of 160 DOFs / 20 DOFs",
         f"{sc['chain_160_s']:.2f} / {sc['chain_20_s']:.2f} s = {sc['chain_160_over_20']:.2f}", "≤ 5"],
        ["derive: cold roots, 20 pipes / 4 pipes in series",
         f"{sc['pipes_20_s']:.2f} / {sc['pipes_4_s']:.2f} s = {sc['pipes_20_over_4']:.2f}", "≤ 5"],
    ])


if __name__ == "__main__":  # pragma: no cover
    import json

    json.dump(scaling(lambda m: print(f"[hpsnet] {m}", file=sys.stderr)), sys.stdout, indent=2)
    print()
