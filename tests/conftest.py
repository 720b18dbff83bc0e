"""Shared test set-up: a deterministic hypothesis profile and a private code cache."""

import os

import pytest
from hypothesis import settings

settings.register_profile(
    "deterministic", derandomize=True, deadline=None, print_blob=True, max_examples=50
)
settings.load_profile("deterministic")


@pytest.fixture(scope="session", autouse=True)
def _private_code_cache(tmp_path_factory):
    """Generated code goes to a fresh folder unless the caller chose one (CI reuses nothing)."""
    if "FLEXBVP_CACHE_DIR" not in os.environ:
        os.environ["FLEXBVP_CACHE_DIR"] = str(tmp_path_factory.mktemp("flexbvp-cache"))
    yield


# The paper's two problems, solved once per test session and shared by every module that only
# reads them (solving both takes a few seconds; several modules used to solve them again).
@pytest.fixture(scope="session")
def paper_joint_velocity():
    from flexbvp import load_example, solve

    solution = solve(load_example("paper-joint-velocity"))
    assert solution.success, solution.message
    return solution


@pytest.fixture(scope="session")
def paper_deflection():
    from flexbvp import load_example, solve

    solution = solve(load_example("paper-deflection"))
    assert solution.success, solution.message
    return solution


@pytest.fixture(scope="session", autouse=True)
def _every_folder_reports_one_cost(tmp_path_factory):
    """In every output folder the suite writes, the chosen extremal's cost (the search's table)
    is the reported ``cost.total``, to 1e-9: both come from one integral on the solution's mesh
    (flexbvp.ocp.costs). Checked once the session's tests have run, over every summary.json
    below the session's temporary folder."""
    yield
    import json


    differing = []
    for path in sorted(tmp_path_factory.getbasetemp().rglob("summary.json")):
        try:
            summary = json.loads(path.read_text(encoding="utf-8"))
            total = summary["cost"]["total"]
            chosen = [e for e in summary.get("extremals") or [] if e.get("chosen")]
        except (ValueError, KeyError, TypeError, AttributeError, RecursionError):
            continue  # a file a test wrote broken on purpose
        if not summary.get("success") or not chosen or total is None:
            continue
        if abs(chosen[0]["cost"] - total) > 1e-9 * abs(total):
            differing.append(f"{path}: extremal {chosen[0]['cost']!r}, cost.total {total!r}")
    assert not differing, "\n".join(differing)
