"""The one place the version is written: the package reads it here and pyproject.toml reads it
through setuptools' dynamic ``version = {attr = ...}``, so the two cannot drift."""

__version__ = "0.1.0"
