"""The HTML report and the figures (layer 11)."""

from robotcal.report._html import (
    render_report,
    write_report,
)
from robotcal.report._plots import (
    plot_accuracy_maps,
    plot_comparison,
    plot_convergence,
)

__all__ = [
    "plot_accuracy_maps",
    "plot_comparison",
    "plot_convergence",
    "render_report",
    "write_report",
]
