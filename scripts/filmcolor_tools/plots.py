"""Matplotlib for the filmcolor scripts: the Agg backend (files only, no display) and shared helpers.

Import ``plt`` from here, never ``matplotlib.pyplot`` directly, so that the
backend is chosen before pyplot loads. Figure functions elsewhere return
``(fig, ax)`` and pass ``**kwargs`` on (colour-science plotting conventions).
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402

__all__ = ["matplotlib", "plt", "save_figure", "colormap_with_bad"]


def save_figure(fig, path, **savefig_kwargs):
    """Write ``fig`` to ``path`` (PNG unless the name says otherwise) and close it."""
    fig.savefig(str(path), **savefig_kwargs)
    plt.close(fig)


def colormap_with_bad(name, bad_colour):
    """A copy of the colour map ``name`` drawing masked / NaN cells in ``bad_colour`` (e.g. "0.55", grey)."""
    cmap = plt.get_cmap(name).copy()
    cmap.set_bad(bad_colour)
    return cmap
