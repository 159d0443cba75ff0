"""Experiments: the paper's studies as plain functions over a Backend (tracking accuracy, the demo, ...).

Import the submodules directly (``magbot6d.experiments.tracking``, ``magbot6d.experiments.demo``); nothing here
imports MuJoCo or matplotlib at package import time.
"""
