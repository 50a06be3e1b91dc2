"""Layer 6, the command line: parses, calls the library, prints. One module per command group."""

from uavcine.cli.app import main

__all__ = ["main"]
