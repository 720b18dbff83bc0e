"""A tip path in the path parameter s with its derivatives written by hand, for the tests of
the timing law (flexbvp.ocp.timing)."""

from __future__ import annotations

import numpy as np


def cosine_path(s, order=4):
    """``x = 2 cos(2 s)``: the paper's path (eq. 24, ``x = 2 cos t`` on ``[0, 2]``) at
    ``s = t / 2``, and its derivatives in s."""
    s = np.atleast_1d(np.asarray(s, dtype=float))
    jets = [
        2 * np.cos(2 * s),
        -4 * np.sin(2 * s),
        -8 * np.cos(2 * s),
        16 * np.sin(2 * s),
        32 * np.cos(2 * s),
    ]
    return tuple(j[None, :] for j in jets[: order + 1])
