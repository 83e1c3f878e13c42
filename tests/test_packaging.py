"""Packaging: the bundled scenarios ship in the wheel and resolve by name from any install.

A non-editable ``pip install .`` once left the scenarios behind (``baxter-lfd run`` failed with
``.../site-packages/scenarios/pour.toml: no such scenario file``). ``scenarios/`` is now a package
with its ``.toml`` files as package data, found by :func:`cli.scenario.scenario_dir` through
``importlib.resources``. CI (``.ci/run``) also installs the wheel into a fresh venv and runs
``pour`` and ``draw_sine`` from an empty directory; these checks are the fast part of that.
"""

from __future__ import annotations

import configparser
import fnmatch
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from setuptools import find_packages

from cli.scenario import find_scenario, load_scenario, scenario_dir

REPO = Path(__file__).resolve().parent.parent
TOML_FILES = sorted(p.name for p in (REPO / "scenarios").glob("*.toml"))


def _setup_cfg() -> configparser.ConfigParser:
    cfg = configparser.ConfigParser()
    cfg.read(REPO / "setup.cfg", encoding="utf-8")
    return cfg


def _lines(value: str) -> list[str]:
    return [line.strip() for line in value.splitlines() if line.strip()]


def test_there_are_bundled_scenarios():
    assert "pour.toml" in TOML_FILES and len(TOML_FILES) >= 4


def test_scenario_dir_is_the_scenarios_package_of_this_tree():
    assert (REPO / "scenarios" / "__init__.py").is_file()
    assert scenario_dir().resolve() == (REPO / "scenarios").resolve()


@pytest.mark.parametrize("name", [Path(n).stem for n in TOML_FILES])
def test_every_bundled_scenario_resolves_by_name_and_validates(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                       # by name, from a directory without scenarios
    path = find_scenario(name)
    assert path == scenario_dir() / f"{name}.toml" and path.is_file()
    assert find_scenario(f"{name}.toml") == path
    assert load_scenario(path)["name"] == name


def test_setup_cfg_packages_the_scenarios():
    cfg = _setup_cfg()
    include = _lines(cfg["options.packages.find"]["include"])
    assert "scenarios" in find_packages(where=str(REPO), include=include)
    patterns = _lines(cfg["options.package_data"]["scenarios"].replace(",", "\n"))
    unpackaged = [n for n in TOML_FILES if not any(fnmatch.fnmatch(n, p) for p in patterns)]
    assert not unpackaged, f"not in [options.package_data] scenarios: {unpackaged}"


def test_wheel_contains_the_scenarios(tmp_path):
    """``pip wheel --no-deps`` (about 5 s with build isolation) on a copy of the sources, so that
    the build leaves no ``build/`` or ``*.egg-info`` in the working tree."""
    src = tmp_path / "src"
    src.mkdir()
    for name in ("setup.cfg", "pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for package in ("dmp_pipeline", "envs", "cli", "scenarios"):
        shutil.copytree(REPO / package, src / package, ignore=ignore)
    out = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(out), str(src)],
                   check=True, timeout=300)
    (wheel,) = out.glob("baxter_lfd-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {"scenarios/__init__.py", "cli/scenario.py"} | {f"scenarios/{n}" for n in TOML_FILES}
    assert expected <= names, f"missing from the wheel: {sorted(expected - names)}"
