"""Reports of a run: an MCAP log of its time series and PNG figures of them."""

from lagless.report.claims import Claim, metric_text
from lagless.report.figures import plot_comparison, plot_figures
from lagless.report.mcap_log import read_mcap, write_mcap

__all__ = ["Claim", "metric_text", "plot_comparison", "plot_figures", "read_mcap", "write_mcap"]
