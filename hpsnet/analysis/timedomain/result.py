"""A simulation result (sampled signals), its files, and the integration error."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hpsnet.core.errors import ModelError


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
        ``np.savetxt(fmt="%.9g", delimiter=",")`` (:mod:`.csvtext`)."""
        arr = np.vstack([self.t[None, :], self.data]).T
        head = ",".join(["t"] + self.columns) + "\n"
        if not arr.size:
            return head
        return head + format_rows(arr)

    def write(self, path: str) -> None:
        from hpsnet.core.output import atomic_write

        if str(path).endswith(".npz"):
            import io

            buf = io.BytesIO()
            # uncompressed: deflate made a rate_3 result 27 % smaller but took 0.4 s of a 0.8 s integration (12x savez)
            np.savez(buf, t=self.t, data=self.data, columns=np.array(self.columns), complete=self.complete)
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


def format_rows(arr: np.ndarray) -> str:
    """The CSV text of the rows of ``arr`` (n_rows, n_columns), each value ``'%.9g'`` (:mod:`.csvtext`)."""
    from .csvtext import format_flat

    return format_flat(np.ascontiguousarray(arr, dtype=float).ravel().tolist(), arr.shape[1])
