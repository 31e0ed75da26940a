"""The output directory of a study: its state, the result chunks, the assembled files.

::

    DIR/study.json              what the study is (digests of the study file, the model and the sample
                                matrix), its columns, nominal outputs and chunking -- written before any
                                sample runs
    DIR/chunks/chunk-00012.json the results of samples [12·c, 13·c) (c = the chunk size), each written
                                atomically (temporary file + os.replace) when the chunk is done
    DIR/samples.csv             assembled from the chunks, one row per sample in sample order
    DIR/summary.json            the statistics (and SALib's indices), from samples.csv's values

A chunk is complete or absent, whatever stops the run (Ctrl-C, SIGTERM, a power cut), and chunks do
not depend on each other or on the order they finish in: ``--resume`` reads the chunks there are,
computes the others, and assembles the same files as an uninterrupted run.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path

from hpsnet.core.errors import ModelError
from hpsnet.core.output import atomic_write

FORMAT = 1


def _dumps(obj) -> str:
    return json.dumps(clean(obj), indent=1, allow_nan=False)


def clean(obj):
    """NaN/inf -> None, numpy scalars -> Python, recursively (JSON without NaN)."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return clean(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


class Store:
    def __init__(self, root: Path):
        self.root = Path(root)
        self.chunks_dir = self.root / "chunks"
        self.state: dict = {}

    # -- state ------------------------------------------------------------------------------------
    @property
    def state_path(self) -> Path:
        return self.root / "study.json"

    def read_state(self) -> dict | None:
        try:
            return json.loads(self.state_path.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:
            raise ModelError(f"cannot read {self.state_path}: {exc}", where="--resume") from None

    def write_state(self, state: dict) -> None:
        self.state = state
        self.root.mkdir(parents=True, exist_ok=True)
        self.chunks_dir.mkdir(exist_ok=True)
        atomic_write(str(self.state_path), _dumps(state))

    def check_resume(self, state: dict, *, study_file: str, study_digest: str, model_digest: str, design_digest: str) -> None:
        where = "--resume"
        if state.get("format") != FORMAT:
            raise ModelError(f"{self.root} holds a study of another format ({state.get('format')!r}); use another --out", where=where)
        if state.get("study_digest") != study_digest:
            raise ModelError(f"{self.root} was written by a different study file (the study file {study_file} changed since: "
                             f"digest {study_digest[:12]} vs {str(state.get('study_digest'))[:12]}); --resume needs the same file: "
                             "undo the change, or run it into another --out", where=where)
        if state.get("model_digest") != model_digest:
            raise ModelError(f"the model file changed since {self.root} was started (digest {model_digest[:12]} vs "
                             f"{str(state.get('model_digest'))[:12]}); --resume needs the same model: run it into another --out",
                             where=where)
        if state.get("design_digest") != design_digest:
            raise ModelError(f"the sample matrix of the study differs from the one {self.root} was started with (another "
                             "version of SALib/scipy/numpy?); run it into another --out", where=where)

    # -- chunks -----------------------------------------------------------------------------------
    def chunk_path(self, k: int) -> Path:
        return self.chunks_dir / f"chunk-{k:05d}.json"

    def write_chunk(self, res: dict) -> None:
        data = {"study_digest": self.state.get("study_digest"), **res}
        atomic_write(str(self.chunk_path(res["chunk"])), _dumps(data))

    def read_chunks(self, n_chunks: int, chunk_size: int, n_samples: int, n_columns: int) -> dict[int, dict]:
        """The complete, valid chunks of this study (a stray or foreign file is ignored and recomputed)."""
        out = {}
        if not self.chunks_dir.is_dir():
            return out
        digest = self.state.get("study_digest")
        for p in sorted(self.chunks_dir.glob("chunk-*.json")):
            try:
                k = int(p.stem.split("-", 1)[1])
                d = json.loads(p.read_text())
            except (ValueError, OSError):
                continue
            if not (0 <= k < n_chunks) or d.get("study_digest") != digest or d.get("chunk") != k:
                continue
            first = k * chunk_size
            n = min(chunk_size, n_samples - first)
            if d.get("first") != first or d.get("n") != n or len(d.get("status", ())) != n or len(d.get("outputs", ())) != n \
                    or any(len(r) != n_columns for r in d["outputs"]):
                continue
            out[k] = d
        return out

    # -- assembled files --------------------------------------------------------------------------
    def write_samples(self, names, columns, int_columns, X, results: dict[int, dict]) -> int:
        """samples.csv from the chunks in ``results`` (only the samples they hold); returns the row count."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["sample", *names, "status", "message", *columns])
        ints = [c in int_columns for c in columns]
        rows = 0
        for k in sorted(results):
            d = results[k]
            for j in range(d["n"]):
                i = d["first"] + j
                out = d["outputs"][j]
                w.writerow([i, *(repr(float(v)) for v in X[i]), d["status"][j], d["message"][j],
                            *("" if v is None else (str(int(v)) if isint else repr(float(v))) for v, isint in zip(out, ints))])
                rows += 1
        atomic_write(str(self.root / "samples.csv"), buf.getvalue())
        return rows

    def write_summary(self, summary: dict) -> None:
        atomic_write(str(self.root / "summary.json"), _dumps(summary) + "\n")

    def exists(self) -> bool:
        return self.state_path.exists()


def default_out(study_file: str) -> Path:
    """``./STEM.study`` in the current directory."""
    return Path(os.getcwd()) / f"{Path(study_file).stem}.study"
