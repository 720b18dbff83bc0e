"""The collocation methods say, while they run, which mesh they are on
(:mod:`flexbvp.solvers.work_status`), and say nothing once they have ended."""

import numpy as np
import pytest

from flexbvp.solvers import solve_bvp, work_status


@pytest.mark.parametrize("method", ["collocation", "collocation6"])
def test_a_solve_notes_its_mesh_while_it_runs_and_clears_the_note_at_its_end(method):
    # y'' = -y on [0, pi/2], y(0) = 0, y(pi/2) = 1: y = sin t. The right-hand side records
    # the note each time it is called, as the heartbeat would read it.
    seen = []

    def fun(t, y):
        seen.append(work_status.current())
        return np.vstack([y[1], -y[0]])

    def fun_jac(t, y):
        jac = np.zeros((2, 2, t.size))
        jac[0, 1], jac[1, 0] = 1.0, -1.0
        return jac

    def bc(ya, yb):
        return np.array([ya[0], yb[0] - 1.0])

    t = np.linspace(0.0, np.pi / 2, 3)
    solution = solve_bvp(
        fun, bc, t, np.zeros((2, t.size)), fun_jac=fun_jac, tol=1e-10, method=method
    )
    assert solution.success
    assert np.allclose(solution.sol(1.0)[0], np.sin(1.0), atol=1e-8)
    notes = [text for text in seen if text]
    assert notes, "no note was made while the solve ran"
    assert all(text.startswith(f"{method} on a mesh of ") for text in notes)
    # the mesh grew from 3 nodes (tol 1e-10): a later note names a larger mesh
    sizes = [int(text.split("mesh of ")[1].split()[0]) for text in notes]
    assert max(sizes) > 3
    assert work_status.current() == ""
