"""The command line: a thin typer layer over :mod:`mmtrack.jobs`, and the console output."""
