"""The fast CSV writer (wmrctl/core/csvfile.py) writes the bytes of pandas' ``to_csv``."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from wmrctl.core import csvfile


def _pandas_bytes(table, path):
    table.to_csv(path, index=False, float_format="%.10g")
    return path.read_bytes()


def _ours_bytes(table, path):
    csvfile.write_csv(table, path, float_format="%.10g")
    return path.read_bytes()


SPECIAL = [
    0.0, -0.0, 1.0, -1.5, 1e-300, 5e-324, -5e-324, 1.7976931348623157e308, np.inf, -np.inf,
    0.1 + 0.2, 123456789.0123456, 1e16, 2.0**53 + 2, 1 / 3, -2 / 3, 1e-5, 1e10,
]  # fmt: skip


def test_special_floats_give_the_bytes_of_pandas(tmp_path):
    """Signed zeros, subnormals, the largest float, infinities and ten-digit boundaries are
    written as pandas writes them (and the fast path is the one taken)."""
    table = pd.DataFrame({"t": SPECIAL, "x_ref": SPECIAL[::-1], "e_theta": np.roll(SPECIAL, 3)})
    assert csvfile._fast(table)
    assert _ours_bytes(table, tmp_path / "a.csv") == _pandas_bytes(table, tmp_path / "b.csv")


@settings(max_examples=40, deadline=None)
@given(
    arrays(
        np.float64, st.tuples(st.integers(1, 30), st.integers(1, 6)),
        elements=st.floats(allow_nan=False, allow_infinity=True, width=64),
    )
)  # fmt: skip
def test_any_finite_or_infinite_float_table_gives_the_bytes_of_pandas(values):
    """For any table of float64 without NaN the text is pandas' to_csv text, byte for byte."""
    table = pd.DataFrame(values, columns=[f"c{j}" for j in range(values.shape[1])])
    ours = csvfile.csv_text(table)
    assert ours == table.to_csv(index=False, float_format="%.10g")


@pytest.mark.parametrize(
    "table",
    [
        pd.DataFrame({"a": [1.0, np.nan, 3.0]}),  # NaN: pandas writes an empty field
        pd.DataFrame({"controller": ["fuzzy", "x"], "iae": [1.25, 2.0]}),  # strings
        pd.DataFrame({"n": [1, 2], "v": [0.5, 0.25]}),  # an integer column
        pd.DataFrame({"ok": [True, False], "v": [0.5, 0.25]}),  # a boolean column
        pd.DataFrame({"a,b": [1.0], 'say "x"': [2.0]}),  # names pandas quotes
        pd.DataFrame({"a": np.array([1.5, 2.5], dtype=np.float32)}),  # float32
        pd.DataFrame({"a": np.zeros(0)}),  # no rows
    ],
    ids=["nan", "strings", "int", "bool", "quoted-names", "float32", "empty"],
)
def test_other_tables_go_to_pandas_and_give_its_bytes(table, tmp_path):
    """A table the one-format-per-row path cannot write exactly is written by pandas itself."""
    assert _ours_bytes(table, tmp_path / "a.csv") == _pandas_bytes(table, tmp_path / "b.csv")


def test_a_simulated_time_series_gives_the_bytes_of_pandas(short, tmp_path):
    """The time series of a run (what ``wmrctl compare`` writes) takes the fast path and its file
    is byte-identical to pandas' ``to_csv(index=False, float_format="%.10g")``."""
    from wmrctl.engines.simulate import simulate

    result = simulate(short, "backstepping", engine="direct")
    assert csvfile._fast(result.timeseries)
    ours = _ours_bytes(result.timeseries, tmp_path / "a.csv")
    assert ours == _pandas_bytes(result.timeseries, tmp_path / "b.csv")
