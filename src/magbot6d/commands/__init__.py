"""CLI command modules; :mod:`magbot6d.cli` imports each one, and each attaches its commands.

A module here imports ``typer`` and :mod:`magbot6d.commands.app` (for ``app``, ``experiment_app``,
``calibrate_app``, ``analyze_app``, ``user_errors``, ``out``, ``err``) at import time, never :mod:`magbot6d.cli`
(no import cycle), and everything heavy inside its functions.
"""
