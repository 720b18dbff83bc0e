"""The limits a saved plan's control law is rebuilt with (flexbvp.saved_solution): those the
record of the solve names (``summary.json["limits"]["smoothing"]["solved_limits"]``), at the
bounds it names, and no other. On a tip path in s the limit ``s_dot >= 0`` is always among the
built problem's items but only solved with when the plan ran backwards without it; a barrier it
was not solved with would change the rebuilt controls and torques."""

from __future__ import annotations

import numpy as np

from flexbvp.ocp.limits import PATH_SPEED, LimitItem
from flexbvp.saved_solution import _solved_items

TORQUE = LimitItem("torque", 0, -80.0, 80.0, 80.0)
SPEED = LimitItem(PATH_SPEED, 0, 0.0, np.inf, 1.0)


def test_a_limit_the_solve_did_not_use_is_left_out():
    solved = {TORQUE.label: [-80.0, 80.0]}  # the plan kept s_dot >= 0 without its limit
    (item,) = _solved_items((TORQUE, SPEED), solved)
    assert item.label == TORQUE.label and (item.lower, item.upper) == (-80.0, 80.0)


def test_the_limits_solved_with_keep_their_solved_bounds():
    # the move of the torque limit stopped at 90 N m; s_dot >= 0 was solved with (open above)
    solved = {TORQUE.label: [-90.0, 90.0], SPEED.label: [0.0, None]}
    torque, speed = _solved_items((TORQUE, SPEED), solved)
    assert (torque.lower, torque.upper) == (-90.0, 90.0)
    assert (speed.lower, speed.upper) == (0.0, np.inf)


def test_without_a_record_the_asked_limits_stand():
    assert _solved_items((TORQUE, SPEED), None) is None
