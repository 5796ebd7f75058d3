"""Writing a table as CSV, byte for byte as ``DataFrame.to_csv(index=False, float_format=...)``.

pandas formats every float of a ``float_format`` CSV with one Python ``%`` call each (a 6001 x
25 time series: 150,000 calls, 0.5 s). A table whose columns are all float64, finite or not but
never NaN, with plain string column names, is written here with one ``%`` per row (one format
string for the whole row), about five times faster and with the same bytes: ``"%.10g" % v`` is
what pandas applies to each value, ``,`` and ``\\n`` are its separator and line end, and such a
header needs no quoting. Any other table (NaN, written as an empty field by pandas; a string,
integer or boolean column; a name that would be quoted) goes to pandas itself.

``tests/core/test_csvfile.py`` checks the bytes against pandas.
"""

from __future__ import annotations

import os

import numpy as np

__all__ = ["write_csv", "csv_text"]

#: Characters that make pandas quote a column name (QUOTE_MINIMAL: separator, quote, line ends).
_QUOTED = (",", '"', "\n", "\r")


def _fast(table) -> bool:
    if os.linesep != "\n":  # pandas ends lines with os.linesep
        return False
    names = list(table.columns)
    if not names or not all(isinstance(n, str) and not any(c in n for c in _QUOTED) for n in names):
        return False
    if not all(dtype == np.float64 for dtype in table.dtypes):
        return False
    return not np.isnan(table.to_numpy()).any()


def csv_text(table, float_format="%.10g") -> str:
    """The text ``table.to_csv(index=False, float_format=float_format)`` returns.

    Parameters
    ----------
    table : pandas.DataFrame
    float_format : str
        A ``%`` format for one float (wmrctl writes ``"%.10g"``).

    Returns
    -------
    str
    """
    if not _fast(table):
        return table.to_csv(index=False, float_format=float_format)
    header = ",".join(table.columns) + "\n"
    row = ",".join([float_format] * table.shape[1]) + "\n"
    return header + "".join(map(row.__mod__, map(tuple, table.to_numpy().tolist())))


def write_csv(table, path, float_format="%.10g") -> None:
    """Write ``table`` to ``path`` as ``table.to_csv(path, index=False, float_format=...)`` does.

    Parameters
    ----------
    table : pandas.DataFrame
    path : str or pathlib.Path
    float_format : str
        A ``%`` format for one float (wmrctl writes ``"%.10g"``).
    """
    if not _fast(table):
        table.to_csv(path, index=False, float_format=float_format)
        return
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(csv_text(table, float_format))
