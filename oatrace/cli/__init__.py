"""Command-line interface (typer): the composition root that picks sinks and parses arguments."""

from oatrace.cli.app import app, main

__all__ = ["app", "main"]
