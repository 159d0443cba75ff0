"""Plots (matplotlib, drawn off-screen with the Agg canvas; importing this package sets no global backend)."""

from magbot6d.plots.workspace_plot import plot_workspace

__all__ = ["plot_workspace"]
