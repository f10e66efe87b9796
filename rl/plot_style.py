"""How the project's plots tell methods apart: a colour and a line style of each line's own."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

LINE_STYLES = ("-", "--", "-.", ":")


def method_style(k: int) -> dict:
    """A colour and line style of its own for the k-th line of a plot (10 colours x 4 styles before a
    repeat): no two methods of one figure look alike."""
    colours = plt.colormaps["tab10"].colors
    return {"color": colours[k % len(colours)], "linestyle": LINE_STYLES[(k // len(colours)) % len(LINE_STYLES)]}
