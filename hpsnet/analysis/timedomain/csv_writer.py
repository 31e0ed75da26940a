"""The streamed CSV's writer process (:class:`hpsnet.analysis.timedomain.stream.CSVStream` starts it).

Run as a script, ``python -E -s -S csv_writer.py BUF_FD OUT_FD WIDTH CAPACITY``: a fresh interpreter
with the standard library only (no site, no numpy, no hpsnet; :mod:`csvtext` is found beside this
file).  ``BUF_FD`` is the shared buffer of ``CAPACITY`` rows of ``WIDTH`` float64 values, ``OUT_FD``
the temporary output file.  On stdin: the header (8-byte length, then the bytes), then 8-byte row
counts as rows become ready, then -1.  Exit 0 when everything was written; otherwise the reason is
on stderr.
"""
import mmap
import os
import struct
import sys

_COUNT = struct.Struct("<q")


def _read(fh, n: int) -> bytes:
    b = fh.read(n)
    return b if b is not None and len(b) == n else b""


def main(argv) -> int:
    from csvtext import format_flat

    buf_fd, out_fd, width, capacity = (int(a) for a in argv[:4])
    stdin = sys.stdin.buffer
    size = _read(stdin, _COUNT.size)
    if not size:
        return 3
    head = _read(stdin, _COUNT.unpack(size)[0])
    mm = mmap.mmap(buf_fd, max(8, capacity * width * 8), access=mmap.ACCESS_READ)
    values = memoryview(mm).cast("d")
    try:
        with os.fdopen(out_fd, "wb", buffering=1 << 20) as fh:
            fh.write(head)
            done = 0
            while True:
                b = _read(stdin, _COUNT.size)
                if not b:                      # the parent went away without finishing: no file
                    return 3
                j = _COUNT.unpack(b)[0]
                if j < 0:
                    break
                if j > done:
                    fh.write(format_flat(values[done * width:j * width].tolist(), width).encode())
                    done = j
        return 0
    finally:
        values.release()
        mm.close()


if __name__ == "__main__":
    try:
        code = main(sys.argv[1:])
    except OSError as exc:
        sys.stderr.write(exc.strerror or str(exc))
        code = 1
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which raises
        sys.stderr.write(f"{type(exc).__name__}: {exc}")
        code = 1
    sys.exit(code)
