"""The CSV written while a simulation runs (hpsnet.analysis.timedomain.stream): the same bytes as the result's
text, atomic, and nothing left behind when the run fails, is interrupted, or the writer dies."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hpsnet.analysis import timedomain as td
from hpsnet.core.errors import ModelError
from hpsnet.analysis.timedomain import stream
from hpsnet.analysis.timedomain.integrate import STREAM_BLOCK
from test_timedomain import MSD

pytestmark = pytest.mark.skipif(not stream.available(), reason="the streamed CSV needs POSIX file-descriptor passing")

ROOT = Path(__file__).resolve().parents[1]


def _debris(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir() if p.name.startswith(".hpsnet."))


def test_cli_csv_is_the_results_text_byte_for_byte(tmp_path, write_model, run_cli):
    """`simulate --out x.csv` streams the file in blocks while RODAS4 runs; its bytes are
    Result.csv_text() of the same run through the API (one formatter, the same values)."""
    path = write_model(MSD)
    out = tmp_path / "res.csv"
    code, _, err = run_cli("simulate", path, "--scenario", "step", "--out", out)
    assert code == 0, err
    res = td.simulate(path, "step")
    assert res.t.size > 5 * STREAM_BLOCK                    # several blocks went through the writer
    assert out.read_bytes() == res.csv_text().encode()
    assert res.stats["output_s"] > 0                        # ... sampled during the run, timed apart
    assert _debris(tmp_path) == []


def test_failed_run_leaves_only_the_partial_file(tmp_path, write_model, run_cli):
    path = write_model(MSD)
    out = tmp_path / "res.csv"
    code, _, err = run_cli("simulate", path, "--scenario", "blowup", "--out", out)
    assert code == 2 and "partial results up to" in err
    assert not out.exists() and (tmp_path / "res.partial.csv").exists()
    assert _debris(tmp_path) == []


def test_abort_removes_the_file_and_reaps_the_writer(tmp_path):
    s = stream.CSVStream(tmp_path / "x.csv", ["a", "b"], 100)
    s.push(np.arange(10.0), np.ones((2, 10)))
    proc = s.proc
    s.abort()
    assert not (tmp_path / "x.csv").exists() and _debris(tmp_path) == []
    assert proc.returncode is not None                      # reaped: no zombie


def test_rows_pushed_in_pieces_are_the_whole_text(tmp_path):
    """Blocks of any size, a block boundary inside the formatter's own blocks, the last one short."""
    rng = np.random.default_rng(3)
    t = np.arange(5000) * 1e-3
    data = rng.standard_normal((3, 5000)) * 10.0 ** rng.integers(-12, 12, (3, 5000))
    s = stream.CSVStream(tmp_path / "x.csv", ["a", "b", "c"], 6000)
    for j0, j1 in ((0, 1), (1, 2049), (2049, 2050), (2050, 4999), (4999, 5000)):
        s.push(t[j0:j1], data[:, j0:j1])
    s.close()
    want = td.Result(t, ["a", "b", "c"], data).csv_text()
    assert (tmp_path / "x.csv").read_text() == want
    np.testing.assert_array_equal(np.loadtxt(tmp_path / "x.csv", delimiter=",", skiprows=1)[:, 1:].T,
                                  np.array([[float("%.9g" % v) for v in row] for row in data]))


def test_a_killed_writer_is_a_one_line_error_and_no_file(tmp_path):
    s = stream.CSVStream(tmp_path / "x.csv", ["a"], 100)
    s.push(np.arange(3.0), np.ones((1, 3)))
    s.proc.kill()
    s.proc.wait()
    s.push(np.arange(3.0, 6.0), np.ones((1, 3)))            # the pipe is broken: not raised here
    with pytest.raises(ModelError, match=r"cannot write .*x\.csv.*writer process ended with status -9"):
        s.close()
    assert not (tmp_path / "x.csv").exists() and _debris(tmp_path) == []


def test_the_writer_reports_its_own_error(tmp_path, monkeypatch):
    """What the writer says on failure reaches the parent's one-line error."""
    script = tmp_path / "bad_writer.py"
    script.write_text("import sys\nsys.stdin.buffer.read()\nsys.stderr.write('RuntimeError: formatter exploded')\nsys.exit(1)\n")
    monkeypatch.setattr(stream, "WRITER", script)
    s = stream.CSVStream(tmp_path / "x.csv", ["a"], 10)
    s.push(np.arange(2.0), np.ones((1, 2)))
    with pytest.raises(ModelError, match="RuntimeError: formatter exploded"):
        s.close()
    assert not (tmp_path / "x.csv").exists() and _debris(tmp_path) == []


def test_sigterm_mid_run_leaves_nothing(tmp_path):
    """SIGTERM while the CSV is being streamed: exit 130, no file, no temporary file, no writer left."""
    out = tmp_path / "long.csv"
    env = dict(os.environ, HPSNET_CACHE_DIR=os.environ.get("HPSNET_CACHE_DIR", str(tmp_path / "cache")))
    model = ROOT / "models" / "hps_kinematic.toml"
    subprocess.run([sys.executable, "-m", "hpsnet", "simulate", str(model), "--scenario", "rate_3", "--t-end", "0.01",
                    "--quiet"], check=True, env=env, capture_output=True)      # compiled before the timed run
    proc = subprocess.Popen([sys.executable, "-m", "hpsnet", "simulate", str(model), "--scenario", "rate_3",
                             "--t-end", "100", "--sample-rate", "2000", "--out", str(out), "--quiet"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not _debris(tmp_path) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)                                     # the writer's temporary file exists: streaming
    assert _debris(tmp_path), "the run never started streaming"
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not out.exists() and _debris(tmp_path) == []
