"""A simulation result (sampled signals), its files, and the integration error."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError


class IntegrationError(ModelError):
    """The integration failed (step size underflow, non-finite state, inner solve)."""

    def __init__(self, message, *, file=None, where=None, t_reached=None, state=None, partial=None):
        super().__init__(message, file=file, where=where)
        self.t_reached = t_reached
        self.state = state
        self.partial = partial


@dataclass
class Result:
    """A simulation result: ``t`` (n,), ``columns`` names, ``data`` (n_columns, n)."""

    t: np.ndarray
    columns: list[str]
    data: np.ndarray
    complete: bool = True
    stats: dict = field(default_factory=dict)
    t_reached: float | None = None
    #: the full state trajectory (n_states, n) when asked for (``integrate(..., keep_states=True)``), else None;
    #: the state names are ``CompiledTime.states``
    states: np.ndarray | None = None

    def __getitem__(self, name):
        try:
            return self.data[self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no signal {name!r}; signals: {', '.join(self.columns)}") from None

    def csv_text(self) -> str:
        """The header ``t,<signal>,...`` and one row per sample, each value ``'%.9g'`` -- the text of
        ``np.savetxt(fmt="%.9g", delimiter=",")``, formatted a block of rows at a time with one
        ``%`` over the block (a quarter faster than savetxt's row loop)."""
        arr = np.vstack([self.t[None, :], self.data]).T
        parts = [",".join(["t"] + self.columns) + "\n"]
        if arr.size:
            n_rows, n_cols = arr.shape
            row = ",".join(["%.9g"] * n_cols) + "\n"
            block = 2048
            full = row * block
            for i in range(0, n_rows, block):
                chunk = arr[i:i + block]
                parts.append((full if chunk.shape[0] == block else row * chunk.shape[0]) % tuple(chunk.ravel().tolist()))
        return "".join(parts)

    def write(self, path: str) -> None:
        from ..report import atomic_write

        if str(path).endswith(".npz"):
            import io

            buf = io.BytesIO()
            np.savez_compressed(buf, t=self.t, data=self.data, columns=np.array(self.columns), complete=self.complete)
            atomic_write(path, buf.getvalue())
        else:
            atomic_write(path, self.csv_text())

    def summary(self, signals: list[str] | None = None) -> dict:
        out = {"final": {c: float(self.data[i, -1]) for i, c in enumerate(self.columns)} if self.t.size else {}}
        ext = {}
        for c in (signals or []):
            if c in self.columns and self.t.size:
                v = self[c]
                ext[c] = {"min": float(np.min(v)), "max": float(np.max(v))}
        out["extrema"] = ext
        return out


def partial_path(path: str) -> str:
    """Where the partial result of a failed run goes: ``out.csv`` -> ``out.partial.csv``."""
    base, ext = (path[:-4], path[-4:]) if path.endswith((".csv", ".npz")) else (path, ".csv")
    return f"{base}.partial{ext}"
