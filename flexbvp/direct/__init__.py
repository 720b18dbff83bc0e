"""A direct transcription of the reduced dynamics: trajectories and costate estimates.

The trapezoidal NLP (:mod:`flexbvp.direct.transcription`) solved by a sparse SQP
(:mod:`flexbvp.direct.sqp`) from naive starts (:mod:`flexbvp.direct.starts`); the multipliers of
its defects estimate the costates, so that the indirect refinement can start at the requested
R (the hybrid approach of von Stryk and Bulirsch; docs/solver.md). With limits, the same NLP with
the limits as inequalities at every node (:mod:`flexbvp.direct.inequalities`), solved by a
primal-dual interior point (:mod:`flexbvp.direct.interior_point`); with limits too tight to be
met, the least excess a motion needs (:mod:`flexbvp.direct.least_peak`).
"""

from .dynamics import DirectProblem, dynamics_and_jacobians, weighted_curvature
from .inequalities import TranscribedLimits
from .interior_point import InteriorPointResult, interior_point
from .least_peak import LeastPeakSolution, solve_least_peak
from .sqp import SQPResult, sqp
from .starts import DEFAULT_STARTS, direct_starts, start_point, uniform_mesh
from .transcription import DirectSolution, Transcription, solve_direct, trapezoid_weights

__all__ = [
    "DEFAULT_STARTS",
    "DirectProblem",
    "DirectSolution",
    "InteriorPointResult",
    "LeastPeakSolution",
    "SQPResult",
    "Transcription",
    "TranscribedLimits",
    "direct_starts",
    "dynamics_and_jacobians",
    "interior_point",
    "solve_direct",
    "solve_least_peak",
    "sqp",
    "start_point",
    "trapezoid_weights",
    "uniform_mesh",
    "weighted_curvature",
]
