"""Slow studies (``-m slow``): the shudder tolerance study of hps_kinematic on the local pool and on a
dask cluster (scheduler and two workers on 127.0.0.1, started and stopped here), and a roots study
of hps_typical against direct root searches."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytestmark = pytest.mark.slow

SHUDDER = """
[study]
model = "{model}"
analysis = "simulate"
method = "latin_hypercube"
samples = 4
seed = 1
[study.vary]
K_B    = {{ tolerance = "5 %" }}
A_p    = {{ tolerance = "5 %" }}
C_TT   = {{ tolerance = "5 %" }}
K_TT   = {{ tolerance = "5 %" }}
Q_pump = {{ tolerance = "5 %" }}
V_cyl  = {{ tolerance = "5 %" }}
E_hose = {{ tolerance = "5 %" }}
T_G    = {{ tolerance = "5 %" }}
[study.simulate]
scenario = "rate_3"
metrics = ["shudder", "max:twist_angle", "final:road_wheel_angle", "max:boost_force@1.0:2.0", "onset:boost_force"]
"""


def read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def test_shudder_study_local_and_on_dask_identical(tmp_path, hps_kinematic):
    pytest.importorskip("distributed")
    from hpsnet.analysis import timedomain as td
    from hpsnet.analysis.postprocess import oscillation_onset, shudder
    from hpsnet.analysis.study.analyses import shudder_growth
    from hpsnet.analysis.study.worker import blas_limit
    from hpsnet.analysis.study.cluster import local_cluster
    from hpsnet.analysis.study.run import run_study

    p = tmp_path / "shudder.toml"
    p.write_text(SHUDDER.format(model=hps_kinematic))
    local = run_study(p, workers=2, out=tmp_path / "local", progress=False)
    assert local.failed == 0 and local.samples == 4
    rows = read_csv(tmp_path / "local" / "samples.csv")
    assert rows[0][9:11] == ["status", "message"]
    assert rows[0][11:] == ["shudder_detected", "shudder_frequency_hz", "shudder_growth", "shudder_onset_s", "max_twist_angle",
                            "final_road_wheel_angle", "max_boost_force_1_2", "boost_force_onset_s", "boost_force_reach_s",
                            "boost_force_peak", "boost_force_start", "boost_force_frequency_hz", "boost_force_level"]
    # sample 0 recomputed directly: the same numbers (with one BLAS thread, as every sample is: a
    # two-thread dot product of the 40k-sample detrending rounds differently)
    names = rows[0][1:9]
    values = dict(zip(names, map(float, rows[1][1:9])))
    with blas_limit():
        r = td.simulate(hps_kinematic, "rate_3", values=values)
        s = shudder(r.t, r["boost_force"])
        growth = shudder_growth(r.t, r["boost_force"], (10.0, 40.0), (1.0, 2.0))
        o = oscillation_onset(r.t, r["boost_force"], band=(15.0, 30.0))   # onset:SIGNAL, no shudder_band given
    assert int(rows[1][11]) == int(s["detected"])
    assert float(rows[1][13]) == growth
    assert float(rows[1][15]) == float(np.max(r["twist_angle"]))
    assert float(rows[1][16]) == float(r["road_wheel_angle"][-1])
    assert [float(v) if v else None for v in rows[1][18:24]] == [o[k] for k in ("onset_s", "reach_s", "peak", "start",
                                                                              "frequency_hz", "level")]
    with local_cluster(2, timeout=90) as (address, procs):
        res = subprocess.run([sys.executable, "-m", "hpsnet", "study", str(p), "--out", str(tmp_path / "dask"),
                              "--scheduler", address, "--json"], capture_output=True, timeout=600)
        assert res.returncode == 0, res.stderr
    assert all(pr.poll() is not None for pr in procs)
    j = json.loads(res.stdout)
    assert j["workers"] == 2 and j["completed"] == 4 and j["failed"] == 0
    assert (tmp_path / "dask" / "samples.csv").read_bytes() == (tmp_path / "local" / "samples.csv").read_bytes()
    assert j["nominal"]["shudder_growth"] == local.summary["nominal"]["shudder_growth"]


def test_roots_study_matches_direct_searches(tmp_path, hps_typical):
    from scipy.optimize import linear_sum_assignment

    from hpsnet.assembly.characteristic import provider
    from hpsnet.analysis.roots import find_roots
    from hpsnet.analysis.study.run import run_study

    p = tmp_path / "roots.toml"
    p.write_text(textwrap.dedent(f"""
        [study]
        model = "{hps_typical}"
        analysis = "roots"
        method = "sobol"
        samples = 2
        seed = 1
        [study.vary]
        V_cyl = {{ tolerance = "10 %" }}
        E_hose = {{ tolerance = "10 %" }}
        [study.roots]
        re = [-200, 1]
        im = [1, 1000]
    """))
    run = run_study(p, workers=2, out=tmp_path / "out", progress=False)
    assert run.samples == 2 * 4 and run.failed == 0
    rows = read_csv(tmp_path / "out" / "samples.csv")
    head = rows[0]
    assert head[5] == "count" and head[6:8] == ["r1_re", "r1_im"]
    prov = provider(hps_typical)
    rect = (-200, 1, 1, 1000)

    def roots(p):
        res = find_roots(lambda s: prov.T(s, p), lambda s: prov.dT(s, p), rect, max_roots=200)
        r = np.asarray(res.roots, complex)
        return res.count, r[np.lexsort((r.real, r.imag))]

    _, nom = roots(prov.values)
    assert len(head) == 6 + 2 * len(nom)
    for row in rows[1:3]:
        pv = prov.values.copy()
        pv[prov.names.index("V_cyl")] = float(row[1])
        pv[prov.names.index("E_hose")] = float(row[2])
        count, r = roots(pv)
        assert int(row[5]) == count
        i, j = linear_sum_assignment(np.abs(nom[:, None] - r[None, :]))
        for a, b in zip(i, j):
            assert float(row[6 + 2 * a]) == r[b].real and float(row[7 + 2 * a]) == r[b].imag
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert set(s["sensitivity"]["r1_im"]) == {"V_cyl", "E_hose"} or "r1_im" in s.get("sensitivity_skipped", {})


def test_dask_retries_the_tasks_of_a_killed_worker(tmp_path):
    """One of the two dask workers is killed mid-study: the scheduler reruns its tasks on the other."""
    pytest.importorskip("distributed")
    import os
    import signal
    import time
    from pathlib import Path

    from hpsnet.analysis.study.cluster import local_cluster
    from hpsnet.analysis.study.run import run_study

    from test_study import MC, TWO_DOF

    (tmp_path / "two_dof.toml").write_text(TWO_DOF)
    p = tmp_path / "study.toml"
    p.write_text(MC.format(samples=6000, seed=8))
    out = tmp_path / "dask"
    with local_cluster(2, timeout=60) as (address, procs):
        proc = subprocess.Popen([sys.executable, "-m", "hpsnet", "study", str(p), "--out", str(out), "--scheduler", address,
                                 "--chunk", "5", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        try:
            t_end = time.monotonic() + 60
            while time.monotonic() < t_end and len(list(Path(out / "chunks").glob("chunk-*.json"))) < 30:
                time.sleep(0.02)
            os.kill(procs[1].pid, signal.SIGKILL)
            stdout, err = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, err
    j = json.loads(stdout)
    assert j["completed"] == 6000 and j["failed"] == 0
    run_study(p, workers=0, out=tmp_path / "ref", progress=False)
    assert (out / "samples.csv").read_bytes() == (tmp_path / "ref" / "samples.csv").read_bytes()
