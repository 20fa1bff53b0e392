"""pytest's collection of the doctests under ``analysis/``.

The repository's ``analysis/`` folder is installed as the package ``rmfac.analysis`` (there is no
top-level package named ``analysis``). pytest's ``--doctest-modules`` would import its files by
their path, as a second copy named ``analysis.*``; here the folder is collected by a collector that
imports each file under its installed name, so the doctests run against the modules users import.
"""
import importlib
import os
from pathlib import Path

import pytest
from _pytest.doctest import DoctestModule

ANALYSIS = Path(__file__).resolve().parent / "analysis"


def installed_name(path):
    """The import name of a file of ``analysis/``: ``analysis/checks/gamma.py`` -> ``rmfac.analysis.checks.gamma``."""
    parts = list(Path(path).resolve().relative_to(ANALYSIS).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(["rmfac", "analysis", *parts])


class InstalledDoctests(DoctestModule):
    """The doctests of one file of ``analysis/``, imported as ``rmfac.analysis.*``."""

    def _getobj(self):
        return importlib.import_module(installed_name(self.path))


class AnalysisFolder(pytest.Directory):
    """A folder of ``analysis/``: its Python files' doctests and its sub-folders (with ``--doctest-modules``)."""

    def collect(self):
        if not self.config.option.doctestmodules:
            return
        for entry in sorted(os.scandir(self.path), key=lambda e: e.name):
            if entry.is_dir() and entry.name != "__pycache__":
                yield AnalysisFolder.from_parent(self, path=Path(entry.path))
            elif entry.is_file() and entry.name.endswith(".py"):
                yield InstalledDoctests.from_parent(self, path=Path(entry.path))


def pytest_collect_directory(path, parent):
    if Path(path).resolve() == ANALYSIS:
        return AnalysisFolder.from_parent(parent, path=Path(path))
    return None
