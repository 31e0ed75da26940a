"""Writing a simulation's CSV while it runs: :class:`CSVStream`, a sink for :func:`~hpsnet.analysis.timedomain.integrate.integrate`.

Formatting 40k rows x 39 values as text takes ~0.3 s of Python (``'%.9g'``), half the
integration of ``hps_kinematic``'s ``rate_3``, and a single process can only do it after the
last step.  A CSVStream starts a writer process (:mod:`.csv_writer`) before the integration.  The
integration hands it each block of finished output rows (:meth:`~CSVStream.push`): they are
copied into a buffer the two processes share (a memory file both map), and the row count is sent
down the writer's stdin.  The writer formats those rows on the other core while the integration
goes on, into a temporary file next to the target.  :meth:`~CSVStream.close` waits for it and makes
the file the target atomically; :meth:`~CSVStream.abort` kills it and removes the file, for a run
that failed or was interrupted.  The text is :meth:`~hpsnet.analysis.timedomain.result.Result.csv_text`
byte for byte (one formatter, :mod:`.csvtext`, on the same values).

The writer is a fresh interpreter (standard library only, ~0.05 s to start on the idle core), not a
fork: a forked child shares the parent's pages copy-on-write, and the parent's every later write to
them (reference counts included) faulted a page copy -- measured +0.02 s on the solver's set-up
alone.  Hand-written because no library does this: ``multiprocessing`` would pickle each block
through a queue (and its shared memory needs a resource-tracker process); the shared buffer and a
pipe of row counts copy nothing twice.  POSIX (``pass_fds``); :func:`available` says whether it
can be used, and the caller writes the file after the run otherwise.
"""
from __future__ import annotations

import contextlib
import os
import signal
import struct
import sys
from pathlib import Path

import numpy as np

from hpsnet.core.output import AtomicFile

_COUNT = struct.Struct("<q")      # a message: the number of rows now in the buffer
_DONE = -1                        # ... or: no more rows
WRITER = Path(__file__).with_name("csv_writer.py")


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
    """Whether a writer process can be started here: POSIX (it inherits two file descriptors) and a
    Python executable to run it (not so in some embedded interpreters)."""
    return os.name == "posix" and bool(sys.executable) and os.path.exists(sys.executable)


def _memory_file(size: int) -> int:
    """A file descriptor of ``size`` bytes of memory both processes can map: a memfd (Linux), else an
    unlinked temporary file."""
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create("hpsnet-csv", 0)
    else:  # pragma: no cover - non-Linux POSIX
        import tempfile

        fd, name = tempfile.mkstemp(prefix=".hpsnet-csv-")
        os.unlink(name)
    try:
        os.ftruncate(fd, size)
    except OSError:
        os.close(fd)
        raise
    return fd


class CSVStream:
    """The CSV of a run with ``columns`` (and ``t`` first) and at most ``capacity`` rows, written to
    ``path`` by a writer process while the run goes on (module docstring)."""

    def __init__(self, path, columns, capacity: int, *, option: str | None = None):
        import mmap
        import subprocess

        self.columns = list(columns)
        self.capacity = int(capacity)
        width = 1 + len(self.columns)
        size = max(8, self.capacity * width * 8)
        self._file = AtomicFile(path, option=option)
        self._mm = self.buf = self.proc = None
        self._buf_fd = -1
        self.rows = 0
        try:
            self._buf_fd = _memory_file(size)
            self._mm = mmap.mmap(self._buf_fd, size)
            self.buf = np.frombuffer(self._mm, dtype=float, count=self.capacity * width).reshape(self.capacity, width)
            # its own session: the terminal's Ctrl-C is the parent's to handle (it aborts the writer)
            self.proc = subprocess.Popen(
                [sys.executable, "-E", "-s", "-S", str(WRITER), str(self._buf_fd), str(self._file.fd), str(width),
                 str(self.capacity)], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                pass_fds=(self._buf_fd, self._file.fd), bufsize=0, start_new_session=True)
        except OSError:                # no process to be had: the caller writes the file at the end
            self._release()
            self._file.abort()
            raise
        os.close(self._file.fd)
        head = (",".join(["t"] + self.columns) + "\n").encode()
        self._send(_COUNT.pack(len(head)) + head)

    def _send(self, data: bytes) -> None:
        try:
            self.proc.stdin.write(data)
        except OSError:                # the writer died (killed): close() reports it
            pass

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
        self._send(_COUNT.pack(j1))

    def close(self) -> None:
        """Wait for the writer and make its file the target; a writer that failed is a one-line error."""
        self._send(_COUNT.pack(_DONE))
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        err = self.proc.stderr.read().decode(errors="replace").strip()
        code = self.proc.wait()
        self._release()
        if code != 0:
            self._file.abort()
            raise self._file.error(err or f"the CSV writer process ended with status {code}")
        self._file.commit()

    def abort(self) -> None:
        """Stop the writer and remove its file (a failed or interrupted run)."""
        if self.proc is not None:
            try:
                self.proc.kill()
            except OSError:
                pass
            for fh in (self.proc.stdin, self.proc.stderr):
                try:
                    fh.close()
                except OSError:
                    pass
            self.proc.wait()
        self._release()
        self._file.abort()

    def _release(self) -> None:
        self.buf = None
        if self._mm is not None:
            try:
                self._mm.close()
            except BufferError:        # pragma: no cover - a view still held
                pass
            self._mm = None
        if self._buf_fd >= 0:
            os.close(self._buf_fd)
            self._buf_fd = -1
