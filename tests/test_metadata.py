"""The package's licence, citation and metadata: present, consistent with one another, and
carried into the installed distribution's metadata."""

from __future__ import annotations

import importlib.metadata
import re
import tomllib
from pathlib import Path

import pytest
import yaml

import flexbvp
from flexbvp._version import __version__

ROOT = Path(__file__).resolve().parents[1]
PAPER_TITLE = "Optimal Path Planning for Flexible Redundant Robot Manipulators"

# The three conditions of the BSD 3-Clause licence as SciPy's LICENSE.txt words them
BSD_3_CLAUSE_CONDITIONS = (
    "Redistributions of source code must retain the above copyright notice",
    "Redistributions in binary form must reproduce the above copyright notice",
    "Neither the name of the copyright holder nor the names of its contributors may be used",
)


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _words(text: str) -> str:
    return " ".join(text.split())


def test_licence_file_is_bsd_3_clause_of_the_developers():
    text = _words((ROOT / "LICENSE").read_text(encoding="utf-8"))
    assert text.startswith("Copyright (c) 2026, the flexbvp developers All rights reserved.")
    for condition in BSD_3_CLAUSE_CONDITIONS:
        assert condition in text
    assert 'THIS SOFTWARE IS PROVIDED BY THE COPYRIGHT HOLDERS AND CONTRIBUTORS "AS IS"' in text


def test_pyproject_declares_the_licence_as_an_spdx_expression():
    project = _pyproject()["project"]
    assert project["license"] == "BSD-3-Clause"
    assert project["license-files"] == ["LICENSE"]
    # PEP 639: a licence classifier beside a licence expression is an error
    assert not [c for c in project["classifiers"] if c.startswith("License ::")]
    assert project["authors"] == [{"name": "the flexbvp developers"}]
    # setuptools reads a licence expression from version 77 on
    (setuptools,) = [r for r in _pyproject()["build-system"]["requires"] if "setuptools" in r]
    assert int(re.fullmatch(r"setuptools>=(\d+)[.\d]*", setuptools)[1]) >= 77


def test_the_version_is_written_once():
    pyproject = _pyproject()
    assert "version" not in pyproject["project"]
    assert "version" in pyproject["project"]["dynamic"]
    dynamic = pyproject["tool"]["setuptools"]["dynamic"]["version"]
    assert dynamic == {"attr": "flexbvp._version.__version__"}
    assert flexbvp.__version__ == __version__


def test_changelog_opens_with_this_version():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    releases = re.findall(r"^## (\S+)", text, flags=re.MULTILINE)
    assert releases[0] == __version__
    assert "0.1.0" in releases


def test_type_marker_is_shipped():
    assert (ROOT / "flexbvp" / "py.typed").is_file()
    assert "py.typed" in _pyproject()["tool"]["setuptools"]["package-data"]["flexbvp"]


def test_citation_file_has_the_cff_required_keys_and_cites_the_paper():
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    # the keys CFF 1.2.0 requires at the top level
    for key in ("cff-version", "message", "title", "authors"):
        assert citation[key], key
    assert citation["cff-version"] == "1.2.0"
    assert citation["type"] == "software"
    assert citation["authors"] == [{"name": "the flexbvp developers"}]
    assert citation["version"] == __version__
    assert citation["license"] == _pyproject()["project"]["license"]
    (paper,) = [r for r in citation["references"] if r["title"] == PAPER_TITLE]
    # a reference requires type, title and authors
    assert paper["type"] == "article"
    assert [a["family-names"] for a in paper["authors"]] == ["Homaei", "Keshmiri"]


def _installed_distribution() -> importlib.metadata.Distribution | None:
    """The installed flexbvp, when it was installed from this checkout at this version."""
    try:
        dist = importlib.metadata.distribution("flexbvp")
    except importlib.metadata.PackageNotFoundError:
        return None
    return dist if dist.version == __version__ else None


def test_installed_metadata_names_the_licence():
    dist = _installed_distribution()
    if dist is None:
        pytest.skip(f"flexbvp {__version__} is not installed here (pip install -e . refreshes it)")
    assert dist.metadata["License-Expression"] == "BSD-3-Clause"
    assert dist.metadata["Author"] == "the flexbvp developers"
    assert "License ::" not in " ".join(dist.metadata.get_all("Classifier") or [])
