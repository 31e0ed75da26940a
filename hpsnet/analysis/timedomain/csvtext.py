"""The text of CSV rows: one formatter for :meth:`~hpsnet.analysis.timedomain.result.Result.csv_text` and the
streamed writer (:mod:`hpsnet.analysis.timedomain.csv_writer`, which runs without numpy or hpsnet: standard
library only, here too).

Each value is ``'%.9g'``, as ``np.savetxt(fmt="%.9g", delimiter=",")``, formatted a block of rows
at a time with one ``%`` over the block: a quarter faster than savetxt's row loop, and measured
faster than ``repr``/``format`` joins, ``np.char.mod`` and ``ndarray.tofile``.
"""

#: rows formatted by one ``%``
BLOCK = 2048


def format_flat(values, width: int) -> str:
    """The CSV text of ``values`` (a sequence of floats, row after row) as rows of ``width`` values."""
    n_rows = len(values) // width
    if n_rows * width != len(values):
        raise ValueError(f"{len(values)} values do not make rows of {width}")
    row = ",".join(["%.9g"] * width) + "\n"
    full = row * BLOCK
    step = BLOCK * width
    parts = []
    for i in range(0, n_rows * width, step):
        chunk = tuple(values[i:i + step])
        parts.append((full if len(chunk) == step else row * (len(chunk) // width)) % chunk)
    return "".join(parts)
