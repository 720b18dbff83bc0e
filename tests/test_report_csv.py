"""trajectory.csv's rows written in one piece: the text the standard library's csv writer writes."""

import csv
import io

import numpy as np

from flexbvp.report import csv_rows


def test_rows_are_the_csv_writers_text_to_the_last_digit():
    rng = np.random.default_rng(7)
    rows = rng.standard_normal((50, 6)) * 10.0 ** rng.integers(-15, 15, size=(50, 6))
    rows[0] = [0.0, -0.0, np.nan, np.inf, -np.inf, 1 / 3]
    rows[1] = [1e-300, -1e300, 123456789012345.0, 2.0**-1074, 1.0, -7.0]
    # the reference: csv.writer with a format per value (how the file was first written)
    stream = io.StringIO()
    csv.writer(stream).writerows([[f"{v:.12g}" for v in row] for row in rows])
    assert csv_rows(rows) == stream.getvalue()
