"""Problem files at the edges: oversized integers and files, and out-of-range physical values.

Each test here pins an input that used to escape validation as a Python exception (ValueError,
MemoryError, OverflowError in the modal integrals) instead of one ConfigError line naming the
field (docs/problem-file.md, "Value ranges").
"""

import copy
import itertools
import math
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
import yaml

from flexbvp.config import load_problem, parse_problem
from flexbvp.examples import example_text
from flexbvp.exceptions import ConfigError
from flexbvp.model.links import link_properties

_PAPER_TEXT = example_text("paper-deflection")
_PAPER = yaml.safe_load(_PAPER_TEXT)


def paper() -> dict:
    return copy.deepcopy(_PAPER)


def problems_of(document) -> list[str]:
    with pytest.raises(ConfigError) as info:
        parse_problem(document)
    return info.value.problems


def file_problems(path) -> list[str]:
    with pytest.raises(ConfigError) as info:
        load_problem(path)
    return info.value.problems


def _replace_once(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


# =========================================================================== huge integers


@pytest.mark.parametrize(
    "literal",
    [
        "1" * 5000,  # beyond Python's int-str conversion limit (4300 digits)
        "-" + "7" * 5000,
        "1" * 400,  # within the limit, but no float is that large
    ],
    ids=["5000-digits", "negative-5000-digits", "400-digits"],
)
def test_huge_yaml_integer_names_the_field(tmp_path, literal):
    path = tmp_path / "big.yaml"
    path.write_text(_replace_once(_PAPER_TEXT, "- length: 4.0", f"- length: {literal}"))
    digits = len(literal.lstrip("-"))
    assert file_problems(path) == [
        f"robot.links[1].length: the integer ({digits} digits) is too large for a float"
    ]


def test_huge_sexagesimal_yaml_integer_is_refused_without_building_it(tmp_path):
    # YAML 1.1 reads 1:2:3 as 1*3600 + 2*60 + 3; 60000 parts would be an integer of ~107000
    # digits, built by 60000 big-number multiplications.
    path = tmp_path / "sexagesimal.yaml"
    literal = ":".join(["59"] * 60_000)
    path.write_text(_replace_once(_PAPER_TEXT, "gravity: 0.0 ", f"gravity: {literal} "))
    (problem,) = file_problems(path)
    assert problem.startswith("robot.gravity: the integer (") and "too large" in problem


def test_huge_yaml_integer_as_a_key_is_an_unknown_key(tmp_path):
    path = tmp_path / "key.yaml"
    # An explicit key ("? key"): a plain key has at most 1024 characters.
    path.write_text(_PAPER_TEXT + "? " + "1" * 5000 + "\n: 3\n")
    (problem,) = file_problems(path)
    assert problem.startswith("<an integer of 5000 digits>: unknown key (valid keys: name, robot")


def test_huge_python_integer_as_a_key_is_an_unknown_key():
    document = paper()
    document["robot"][10**5000] = 1
    (problem,) = problems_of(document)
    assert problem.startswith("robot.<an integer of 5001 digits>: unknown key (valid keys:")


# =========================================================================== file size


def test_oversized_file_is_refused_before_parsing(tmp_path):
    # Valid YAML (a comment) after a valid problem: only the size is wrong.
    path = tmp_path / "padded.yaml"
    path.write_text(_PAPER_TEXT + ("#" * 1023 + "\n") * 2048)
    size = path.stat().st_size
    assert file_problems(path) == [
        f"{path}: the file has {size} bytes, more than the 256 KiB a problem file may have"
    ]


def test_sparse_50_mb_file_is_refused_from_its_size(tmp_path):
    path = tmp_path / "huge.yaml"
    with open(path, "wb") as handle:
        handle.truncate(50 * 2**20)  # sparse: costs no disk
    assert file_problems(path) == [
        f"{path}: the file has {50 * 2**20} bytes, more than the 256 KiB a problem file may have"
    ]


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_endless_file_is_read_no_further_than_the_cap():
    # /dev/zero reports size 0 and never ends: reading it whole can only exhaust memory. Run
    # in a child with its address space capped, so that doing so fails fast instead of
    # taking the machine down.
    code = (
        "import resource\n"
        "from flexbvp.config import load_problem\n"
        "from flexbvp.exceptions import ConfigError\n"
        "soft, hard = resource.getrlimit(resource.RLIMIT_AS)\n"
        "resource.setrlimit(resource.RLIMIT_AS, (2 * 1024**3, hard))\n"
        "try:\n"
        "    load_problem('/dev/zero')\n"
        "except ConfigError as error:\n"
        "    print(error)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout == (
        "/dev/zero: the file has more than the 256 KiB a problem file may have\n"
    )


def test_oversized_text_is_refused_before_parsing():
    from flexbvp.config import MAX_FILE_BYTES, parse_problem_text

    text = _PAPER_TEXT + "#" * MAX_FILE_BYTES
    with pytest.raises(ConfigError) as info:
        parse_problem_text(text, "text")
    assert info.value.problems == [
        f"text: the text has {len(text)} characters, more than the 256 KiB a problem file may have"
    ]


def test_file_at_the_cap_is_read(tmp_path):
    from flexbvp.config import MAX_FILE_BYTES

    assert MAX_FILE_BYTES == 256 * 1024
    path = tmp_path / "full.yaml"
    padding = MAX_FILE_BYTES - len(_PAPER_TEXT.encode()) - 1
    path.write_text(_PAPER_TEXT + "#" * padding + "\n")
    assert path.stat().st_size == MAX_FILE_BYTES
    assert load_problem(path).name == "paper-deflection"


# =========================================================================== physical ranges


def _link(document: dict, index: int = 1) -> dict:
    return document["robot"]["links"][index]


@pytest.mark.parametrize(
    ("where", "key", "value", "message"),
    [
        ("link", "length", 1e308, "robot.links[1].length must be between 1e-06 m and 1e+06 m"),
        ("link", "length", 1e200, "robot.links[1].length must be between 1e-06 m and 1e+06 m"),
        ("link", "length", 1e-100, "robot.links[1].length must be between 1e-06 m and 1e+06 m"),
        (
            "link",
            "density",
            1e308,
            "robot.links[1].density must be between 0.001 kg/m^3 and 1e+06 kg/m^3",
        ),
        ("link", "area", 1e-300, "robot.links[1].area must be between 1e-18 m^2 and 10000 m^2"),
        (
            "link",
            "youngs_modulus",
            1e308,
            "robot.links[1].youngs_modulus must be between 100 Pa and 1e+13 Pa",
        ),
        (
            "link",
            "youngs_modulus",
            5e-324,
            "robot.links[1].youngs_modulus must be between 100 Pa and 1e+13 Pa",
        ),
        (
            "link",
            "second_moment",
            1e308,
            "robot.links[1].second_moment must be between 1e-40 m^4 and 10000 m^4",
        ),
        (
            "link",
            "joint_damping",
            1e300,
            "robot.links[1].joint_damping must be at most 1e+12 N m s/rad",
        ),
        ("robot", "gravity", 1e308, "robot.gravity must be at most 1000 m/s^2"),
        ("payload", "mass", 1e300, "robot.payload.mass must be at most 1e+09 kg"),
        ("payload", "inertia", 1e300, "robot.payload.inertia must be at most 1e+15 kg m^2"),
        ("task", "t_final", 1e308, "task.t_final must be between 1e-06 s and 1e+06 s"),
        ("task", "t_final", 1e-300, "task.t_final must be between 1e-06 s and 1e+06 s"),
    ],
)
def test_out_of_range_physical_value_names_the_field(where, key, value, message):
    document = paper()
    section = {
        "link": _link(document),
        "robot": document["robot"],
        "payload": document["robot"]["payload"],
        "task": document["task"],
    }[where]
    section[key] = value
    assert problems_of(document) == [f"{message} (got {value!r})"]


def test_out_of_range_mass_per_length_names_the_field():
    document = paper()
    link = _link(document, 0)
    del link["density"], link["area"]
    link["mass_per_length"] = 1e300
    assert problems_of(document) == [
        "robot.links[0].mass_per_length must be between 1e-18 kg/m and 1e+08 kg/m (got 1e+300)"
    ]


def test_density_times_area_out_of_range_names_the_link():
    document = paper()
    _link(document).update(density=1e6, area=1e4)
    assert problems_of(document) == [
        "robot.links[1]: density * area must be between 1e-18 kg/m and 1e+08 kg/m "
        "(the range of mass_per_length; got 10000000000.0)"
    ]


def test_natural_frequency_out_of_range_names_the_link():
    # A 1 um stub of a stiff material with a thick section and 20 modes: every input is in
    # its range, but the 20th clamped-free mode, (beta_20 L)^2 sqrt(EI / (mu L^4)) with
    # beta_20 L = 19.5 pi to five digits, is about 5e16 rad/s.
    document = paper()
    link = _link(document)
    link.update(length=1e-6, density=1.0, area=1e-18, youngs_modulus=1e13, second_moment=1e-30)
    link["modes"] = 20
    expected = (19.5 * math.pi) ** 2 * math.sqrt(1e13 * 1e-30 / (1.0 * 1e-18 * 1e-24))
    assert expected > 1e12
    (problem,) = problems_of(document)
    assert problem == (
        f"robot.links[1]: natural frequency of mode 20 is about {expected:.3g} rad/s, more "
        "than 1e+12 rad/s (check length, youngs_modulus, second_moment and the mass)"
    )


def _sensible_arm(length, density, area, youngs_modulus, second_moment, modes=2):
    document = paper()
    _link(document).update(
        length=length,
        density=density,
        area=area,
        youngs_modulus=youngs_modulus,
        second_moment=second_moment,
        modes=modes,
    )
    return document


@pytest.mark.parametrize(
    "link",
    [
        # a 1 mm silicon micro arm, 100 um wide and 10 um thick
        dict(length=1e-3, density=2330, area=1e-9, youngs_modulus=1.7e11, second_moment=8.3e-21),
        # the same with 20 modes (highest clamped-free frequency ~1e8 rad/s)
        dict(
            length=1e-3,
            density=2330,
            area=1e-9,
            youngs_modulus=1.7e11,
            second_moment=8.3e-21,
            modes=20,
        ),
        # a 1 km steel boom: a tube of 1 m diameter and 1 cm wall
        dict(length=1e3, density=7850, area=0.031, youngs_modulus=2e11, second_moment=3.9e-3),
        # a soft silicone rubber link
        dict(length=0.2, density=1100, area=1e-4, youngs_modulus=1e6, second_moment=8e-10),
    ],
)
def test_sensible_arms_are_accepted(link):
    problem = parse_problem(_sensible_arm(**link))
    properties = link_properties(problem.robot.links[1])
    assert np.all(np.isfinite(properties.natural_frequencies))


_CORNERS = {
    "length": (1e-6, 1e6),
    "density": (1e-3, 1e6),
    "area": (1e-18, 1e4),
    "youngs_modulus": (1e2, 1e13),
    "second_moment": (1e-40, 1e4),
}


@pytest.mark.parametrize("discretization", ["modes", "fem"])
@pytest.mark.parametrize("modes", [1, 20])
def test_every_accepted_corner_of_the_ranges_has_finite_modal_integrals(discretization, modes):
    # What validation accepts, the modal integrals (flexbvp/model/links.py) must handle
    # without overflow: every corner of the documented ranges is either refused with a
    # ConfigError or gives finite integrals and frequencies, with no floating-point warning.
    accepted = 0
    for corner in itertools.product(*_CORNERS.values()):
        document = paper()
        _link(document).update(dict(zip(_CORNERS, corner, strict=True)))
        _link(document).update(modes=modes, discretization=discretization)
        if discretization == "fem":
            _link(document)["elements"] = 10
        try:
            problem = parse_problem(document)
        except ConfigError as error:
            assert all(line.startswith("robot.links[1]") for line in error.problems)
            continue
        accepted += 1
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            for link in problem.robot.links:
                properties = link_properties(link)
                values = [
                    properties.mass,
                    properties.first_moment,
                    properties.inertia,
                    properties.modal_mass,
                    properties.modal_stiffness,
                    properties.shape_integral,
                    properties.moment_integral,
                    properties.natural_frequencies,
                ]
                for value in values:
                    assert np.all(np.isfinite(value)), (corner, value)
    assert accepted > 0
