"""Reports of a run: an MCAP log of its time series and PNG figures of them."""

from lagless.report.claims import Claim, willaert_claims
from lagless.report.figures import plot_comparison, plot_figures
from lagless.report.mcap_log import read_mcap, write_mcap
from lagless.report.reproduce import reproduce_willaert

__all__ = [
    "Claim",
    "plot_comparison",
    "plot_figures",
    "read_mcap",
    "reproduce_willaert",
    "willaert_claims",
    "write_mcap",
]
