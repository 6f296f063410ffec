"""Optional dependencies (the package's extras), imported on first use.

A feature whose library is missing says in one line which extra to install
(``pip install linktrack[ros]``) instead of raising a bare ImportError deep
in a run.
"""
from __future__ import annotations

import importlib

# extra -> the PyPI packages it brings (pyproject.toml's optional-dependencies).
EXTRAS = {"ros": "rosbags", "rerun": "rerun-sdk", "ray": "ray"}


class MissingExtra(ImportError, ValueError):
    """An optional dependency is not installed. A ValueError too, so that the
    command line prints it as its one-line message."""


def require(module: str, extra: str, feature: str):
    """Imports `module` (e.g. "rosbags.highlevel") or raises MissingExtra naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise MissingExtra(f"{feature} needs the optional package {EXTRAS[extra]} ({module} could not be "
                           f"imported: {e}); install it with: pip install 'linktrack[{extra}]'") from e
