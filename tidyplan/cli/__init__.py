"""The command line: `tidyplan run|sweep|validate|show|animate|planners|...`."""

from tidyplan.cli.app import main

__all__ = ["main"]
