"""The clamped-free (cantilever) Euler-Bernoulli beam: the roots of ``1 + cos x cosh x = 0``.

The roots ``beta_k L`` give the assumed-mode shapes of a flexible link
(:mod:`flexbvp.model.links`) and its natural frequencies
``omega_k = (beta_k L)^2 sqrt(EI / (mu L^4))``, which validation bounds
(:mod:`flexbvp.config.robot`). NumPy only, importing no other module of the package: the problem
file's layer and the model's both use it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cantilever_roots"]

# Roots of 1 + cos(x) cosh(x) = 0 beyond the first few are pi (k - 1/2) to double precision;
# Newton from that start converges for every k.
_CANTILEVER_START = (1.8751040687119611, 4.6940911329741746, 7.8547574382376126)


def cantilever_roots(count: int) -> np.ndarray:
    """The first ``count`` roots ``beta_k L`` of ``1 + cos(x) cosh(x) = 0``.

    Returns
    -------
    ndarray, shape (count,)
    """
    roots = []
    for k in range(1, count + 1):
        x = _CANTILEVER_START[k - 1] if k <= len(_CANTILEVER_START) else np.pi * (k - 0.5)
        for _ in range(50):
            # divide by cosh to keep the iteration well scaled for large x
            g = np.cos(x) + 1.0 / np.cosh(x)
            dg = -np.sin(x) - np.tanh(x) / np.cosh(x)
            step = g / dg
            x -= step
            if abs(step) < 1e-15 * x:
                break
        roots.append(x)
    return np.array(roots)
