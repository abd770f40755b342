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


#: Axis limits of each driving movement on the paper's device scale (Fig. 3 and Fig. 4 share
#: them): the wheel 40..60 centred at 50, the pedals 50 (released) .. 100, with a margin.
DEVICE_LIMITS: dict[str, tuple[float, float]] = {
    "steer": (38.0, 62.0),
    "accel": (48.0, 102.0),
    "brake": (48.0, 102.0),
}
#: Ticks of each driving movement on the device scale.
DEVICE_TICKS: dict[str, tuple[float, ...]] = {
    "steer": (40.0, 50.0, 60.0),
    "accel": (50.0, 75.0, 100.0),
    "brake": (50.0, 75.0, 100.0),
}
#: Axis labels of the driving movements (the paper's m^w, m^a, m^b).
MOVEMENT_LABELS: dict[str, str] = {
    "steer": "wheel $m^w$",
    "accel": "accelerator $m^a$",
    "brake": "brake $m^b$",
}
#: Trace colours by movement name (others cycle through matplotlib's defaults).
MOVEMENT_COLOURS: dict[str, str] = {"steer": "tab:blue", "accel": "tab:green", "brake": "tab:red"}


def device_scale(movement_names: tuple[str, ...], movements: Any) -> tuple[Any, bool]:
    """``(values, on_device_scale)``: driving movements ``[steer, accel, brake]`` converted to
    the paper's device scale (by :mod:`macrolab.units`), anything else as it is."""
    import numpy as np

    from macrolab.units import DRIVING_MOVEMENTS, normalised_to_device_array

    values = np.asarray(movements, dtype=np.float64)
    if tuple(movement_names) == DRIVING_MOVEMENTS:
        return normalised_to_device_array(values), True
    return values, False
