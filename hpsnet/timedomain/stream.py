"""Writing a simulation's CSV while it runs: :class:`CSVStream`, a sink for :func:`~hpsnet.timedomain.integrate.integrate`.

Formatting 40k rows x 39 values as text takes ~0.3 s of Python (``'%.9g'``), half the
integration of ``hps_kinematic``'s ``rate_3``, and a single process can only do it after the
last step.  A CSVStream forks a writer process before the integration starts.  The integration
hands it each block of finished output rows (:meth:`push`): they are copied into a buffer the
two processes share (an anonymous ``mmap``), and the row count is sent down a pipe.  The writer
formats those rows on the other core while the integration goes on, into a temporary file next
to the target.  :meth:`close` waits for it, and makes the file the target atomically; :meth:`abort`
kills it and removes the file, for a run that failed or was interrupted.  The text is
:meth:`~hpsnet.timedomain.result.Result.csv_text` byte for byte (the same formatter on the same
values).

Hand-written because no library does it: the standard library's ``multiprocessing`` would pickle
each block through a queue; the shared buffer and a pipe of row counts copy nothing twice.
POSIX only (``os.fork``); :func:`available` says whether it can be used, and the caller writes
the file after the run otherwise.
"""
from __future__ import annotations

import contextlib
import os
import signal
import struct

import numpy as np

from ..report import AtomicFile
from .result import format_rows

_COUNT = struct.Struct("<q")      # a message: the number of rows now in the buffer
_DONE = -1                        # ... or: no more rows


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is so that the writer is stopped and its file removed."""


@contextlib.contextmanager
def terminate_as_interrupt():
    """Within: SIGTERM raises :class:`KeyboardInterrupt` (in the main thread; elsewhere a no-op), so
    that a terminated run cleans up as an interrupted one does (the CLI exits 130)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise _Terminated()

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def available() -> bool:
    """Whether a writer process can be forked here (POSIX)."""
    return hasattr(os, "fork") and os.name == "posix"


class CSVStream:
    """The CSV of a run with ``columns`` (and ``t`` first) and at most ``capacity`` rows, written to
    ``path`` by a forked process while the run goes on (module docstring)."""

    def __init__(self, path, columns, capacity: int, *, option: str | None = None):
        import mmap

        self.columns = list(columns)
        self.capacity = int(capacity)
        width = 1 + len(self.columns)
        self._file = AtomicFile(path, option=option)
        self._mm = mmap.mmap(-1, max(8, self.capacity * width * 8))
        self.buf = np.frombuffer(self._mm, dtype=float, count=self.capacity * width).reshape(self.capacity, width)
        self.rows = 0
        head = (",".join(["t"] + self.columns) + "\n").encode()
        try:
            r, w = os.pipe()           # rows ready: parent -> writer
            er, ew = os.pipe()         # the writer's error text: writer -> parent
            pid = os.fork()
        except OSError:                # no process to be had: the caller writes the file at the end
            self._release()
            self._file.abort()
            raise
        if pid == 0:                   # the writer: never returns
            code = 1
            try:
                os.close(w)
                os.close(er)
                code = _writer(r, ew, self._file.fd, self.buf, head)
            finally:
                os._exit(code)
        os.close(r)
        os.close(ew)
        os.close(self._file.fd)
        self.pid, self._w, self._er = pid, w, er

    def push(self, t, data) -> None:
        """Rows ``t`` (m,) with the columns ``data`` (n_columns, m), after those pushed before."""
        m = len(t)
        if not m:
            return
        j0, j1 = self.rows, self.rows + m
        if j1 > self.capacity:
            raise ValueError(f"CSVStream: {j1} rows pushed, capacity {self.capacity}")
        self.buf[j0:j1, 0] = t
        self.buf[j0:j1, 1:] = np.asarray(data).T
        self.rows = j1
        try:
            os.write(self._w, _COUNT.pack(j1))
        except OSError:                # the writer died (killed): close() reports it
            pass

    def close(self) -> None:
        """Wait for the writer and make its file the target; a writer that failed is a one-line error."""
        try:
            os.write(self._w, _COUNT.pack(_DONE))
        except OSError:                # the writer is gone: its status says why
            pass
        os.close(self._w)
        _, status = os.waitpid(self.pid, 0)
        with os.fdopen(self._er, "rb") as fh:
            text = fh.read().decode(errors="replace").strip()
        self._release()
        if os.waitstatus_to_exitcode(status) != 0:
            self._file.abort()
            raise self._file.error(text or f"the CSV writer process ended with status {os.waitstatus_to_exitcode(status)}")
        self._file.commit()

    def abort(self) -> None:
        """Stop the writer and remove its file (a failed or interrupted run)."""
        try:
            os.kill(self.pid, signal.SIGKILL)
        except OSError:
            pass
        for fd in (self._w, self._er):
            try:
                os.close(fd)
            except OSError:
                pass
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:
            pass
        self._release()
        self._file.abort()

    def _release(self) -> None:
        self.buf = None
        try:
            self._mm.close()
        except BufferError:            # pragma: no cover - a view still held
            pass


def _read_count(fd: int):
    b = b""
    while len(b) < _COUNT.size:
        chunk = os.read(fd, _COUNT.size - len(b))
        if not chunk:
            return None
        b += chunk
    return _COUNT.unpack(b)[0]


def _writer(r: int, ew: int, fd: int, buf, head: bytes) -> int:
    """The writer process: format the rows as their counts arrive; 0 when all were written."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the parent's to handle (it aborts us)
    try:
        with os.fdopen(fd, "wb", buffering=1 << 20) as fh:
            fh.write(head)
            done = 0
            while True:
                j = _read_count(r)
                if j is None:                          # the parent went away without closing: no file
                    return 3
                if j == _DONE:
                    break
                if j > done:
                    fh.write(format_rows(buf[done:j]).encode())
                    done = j
        return 0
    except OSError as exc:
        os.write(ew, (exc.strerror or str(exc)).encode())
        return 1
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which raises
        os.write(ew, f"{type(exc).__name__}: {exc}".encode())
        return 1
