"""matplotlib for macrolab's figures: files on a headless machine, inline in a notebook."""

from __future__ import annotations

from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot``, on the file-only Agg backend unless a notebook shows figures.

    Figures are written to files by the apps and by Hydra's joblib workers, which have no
    display; in Jupyter the inline (or widget) backend is kept so ``plt.show()`` shows them.
    """
    import matplotlib

    backend = matplotlib.get_backend().lower()
    if not any(name in backend for name in ("inline", "ipympl", "widget", "nbagg")):
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt
