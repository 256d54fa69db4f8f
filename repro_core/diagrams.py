"""Drawing blocks and signal arrows of the papers' block diagrams (matplotlib).

The schematic figures of both papers (the H-infinity paper's Fig. 2, the teleoperation
paper's Figs. 1-3) are drawn from code objects with these two primitives. Every patch and
text carries a ``gid`` (``block:<name>``, ``text:<name>``, ``arrow:<name>``, ``label:<name>``)
so that tests can count what was drawn.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

__all__ = ["canvas", "box", "arrow"]


def canvas(ax, *, figsize, xlim, ylim, top=0.95):
    """An axes without frame for a block diagram: ``ax`` if given, else a new figure of ``figsize``.

    Returns
    -------
    fig, ax
    """
    if ax is None:
        fig, ax = plt.subplots(figsize=figsize)
        fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=top)
    else:
        fig = ax.figure
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_axis_off()
    return fig, ax


def box(ax, name, center, width, height, title, lines, *, colors=None, line_fontsize=9.0):
    """Rounded box with a bold title and one text line per entry of ``lines``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    name : str
        Block name (for the ``gid`` and the colour lookup in ``colors``).
    center : (float, float)
    width, height : float
    title : str
    lines : sequence of str
        Lines below the title (math allowed).
    colors : dict, optional
        ``{name: face colour}``; white when missing.
    line_fontsize : float

    Returns
    -------
    dict
        The box's edges and centre: ``cx``, ``cy``, ``x0``, ``x1``, ``y0``, ``y1``.
    """
    cx, cy = center
    x0, y0 = cx - width / 2, cy - height / 2
    ax.add_patch(FancyBboxPatch((x0, y0), width, height, boxstyle="round,pad=0.02,rounding_size=0.15",
                                fc=(colors or {}).get(name, "white"), ec="0.25", lw=1.2, gid=f"block:{name}"))
    step = height / (len(lines) + 1.6)
    ax.text(cx, y0 + height - 0.8 * step, title, ha="center", va="center", fontsize=9.5,
            weight="bold", gid=f"text:{name}")
    for i, line in enumerate(lines, start=1):
        ax.text(cx, y0 + height - (0.8 + i) * step, line, ha="center", va="center",
                fontsize=line_fontsize, gid=f"text:{name}")
    return {"cx": cx, "cy": cy, "x0": x0, "x1": x0 + width, "y0": y0, "y1": y0 + height}


def arrow(ax, name, start, end, label="", *, dx=0.0, dy=0.0, head_size=14):
    """Signal arrow from ``start`` to ``end``, its label at the midpoint shifted by (dx, dy)."""
    ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=head_size, lw=1.3,
                                 color="0.15", shrinkA=0, shrinkB=1, gid=f"arrow:{name}"))
    if label:
        mx, my = (start[0] + end[0]) / 2 + dx, (start[1] + end[1]) / 2 + dy
        va = "bottom" if dy > 0 else "top" if dy < 0 else "center"
        ax.text(mx, my, label, ha="center", va=va, fontsize=9, gid=f"label:{name}")
