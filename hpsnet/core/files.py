"""Reading the files a model names (model files, their ``extends``, table CSVs): regular files of
bounded size only, so a path to a device (``/dev/zero``), a pipe or a huge file is a one-line error
instead of a hang or an exhausted memory."""
from __future__ import annotations

import os
import stat

#: the largest model or table file read (a model file is a few kB, a fine 2-D table a few MB)
MAX_BYTES = 16 * 1024 * 1024


class FileRefused(OSError):
    """A path that is not read: not a regular file, or larger than :data:`MAX_BYTES`."""

    def __init__(self, message: str):
        super().__init__(message)
        self.strerror = message


def read_bytes(path, *, limit: int = MAX_BYTES) -> bytes:
    """The bytes of the regular file ``path`` (at most ``limit``); raises ``FileNotFoundError``,
    ``IsADirectoryError``, :class:`FileRefused` or another ``OSError``."""
    st = os.stat(path)
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(21, "Is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise FileRefused("not a regular file (a device, a pipe or a socket)")
    if st.st_size > limit:
        raise FileRefused(f"larger than {limit // (1024 * 1024)} MiB ({st.st_size} bytes)")
    with open(path, "rb") as fh:
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise FileRefused(f"larger than {limit // (1024 * 1024)} MiB")
    return data
