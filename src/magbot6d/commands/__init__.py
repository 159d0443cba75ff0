"""CLI command modules; :func:`magbot6d.cli.main` imports each one, and each attaches its commands.

A module here imports ``typer`` and ``magbot6d.cli`` (for ``app``, ``experiment_app``, ``calibrate_app``,
``analyze_app``, ``user_errors``, ``out``, ``err``) at import time, and everything heavy inside its functions.
"""
