"""Fig. 4: a strip and a scale per movement in Fig. 3's device units, titles that name the
macro, and few artists (what keeps K = 40 fast)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from macrolab.generation.library import Macro, MacroLibrary

DRIVING = ("steer", "accel", "brake")


def generated(k):
    from macrolab.generation.stage import generate_library
    from macrolab.generation.synthetic import synthetic_driving_primitives

    return generate_library(
        synthetic_driving_primitives(n_races=1, seed=0), k=k, eps_duration_ms=1500,
        distance={"name": "diff"}, selector={"name": "maximin"}, seed=0,
    ).library  # fmt: skip


def texts(figure):
    return [t for t in figure.findobj(lambda a: hasattr(a, "get_text")) if t.get_text()]


@pytest.mark.parametrize("k", [3, 40, 120])
def test_titles_and_heading_never_overlap_and_the_artists_stay_few(k):
    from macrolab.generation.figures import macro_figure

    library = generated(k)
    figure = macro_figure(library, title="a long heading " * 4)
    renderer = FigureCanvasAgg(figure).get_renderer()
    titles = [t for t in texts(figure) if re.match(r"b\d+ ", t.get_text())]
    assert len(titles) == len(library)
    boxes = [t.get_window_extent(renderer) for t in titles]
    heading = next(t for t in texts(figure) if t.get_text().startswith("a long heading"))
    head_box = heading.get_window_extent(renderer)
    for i, box in enumerate(boxes):
        assert not box.overlaps(head_box), titles[i].get_text()
        for other in boxes[i + 1 :]:
            assert not box.overlaps(other)
    assert len(figure.axes) == 1
    # per macro a title only; the traces, backgrounds and grid are a handful of collections
    assert len(figure.findobj()) < 3 * len(library) + 150  # the per-macro Axes drew 2,707 at K=40


def test_movements_are_drawn_on_fig3s_device_scale_each_in_its_own_strip():
    from macrolab.generation.figures import macro_figure, macro_title
    from macrolab.units import normalised_to_device

    full_left = Macro(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), np.array([500, 500]),
                      name="left-then-go")  # fmt: skip
    braking = Macro(np.array([[-1.0, 0.0, 1.0]]), np.array([1000]),
                    provenance={"race": 9, "start": 4310, "stop": 4316})  # fmt: skip
    library = MacroLibrary(("steer", "accel", "brake"), [full_left, braking])
    figure = macro_figure(library)
    words = " ".join(t.get_text() for t in texts(figure))
    assert "wheel 40..60" in words and "pedals 50 (released)..100" in words
    assert macro_title(0, full_left) == "b1 left-then-go · 1.00 s"
    assert macro_title(1, braking) == "b2 · 1.00 s\nrace 9, rows 4310-4315"
    assert normalised_to_device(1.0, 0.0, 0.0) == (60.0, 50.0, 50.0)
    axis = figure.axes[0]
    wheel, accel, brake = axis.lines[:3]
    # the wheel's trace spans its strip's full height: full left (60) and full right (40) are
    # the strip's top and bottom, its own scale, not a shared [-1, 1]
    y = np.asarray(wheel.get_ydata(), float)
    wheel_span = np.nanmax(y) - np.nanmin(y)
    y_accel = np.asarray(accel.get_ydata(), float)
    assert wheel_span > 0 and np.nanmax(y_accel) - np.nanmin(y_accel) > 0
    strips = [np.nanmean(np.asarray(line.get_ydata(), float)) for line in (wheel, accel, brake)]
    assert strips[0] > strips[1] > strips[2]  # wheel on top, then accelerator, then brake


def test_a_non_driving_library_keeps_its_own_units():
    from macrolab.generation.figures import macro_figure

    library = MacroLibrary(("jump",), [Macro(np.array([[3.0], [5.0]]), np.array([100, 200]))])
    words = " ".join(t.get_text() for t in texts(macro_figure(library)))
    assert "normalised units" in words and "device" not in words


def test_small_steering_gets_a_wheel_strip_it_shows_in_and_the_figure_says_so():
    from macrolab.generation.figures import macro_figure

    gentle = Macro(np.array([[0.15, 0.5, 0.0], [-0.05, 0.5, 0.0]]), np.array([300, 300]))
    shown = [t.get_text() for t in texts(macro_figure(MacroLibrary(DRIVING, [gentle])))]
    assert any("the wheel strip shows 48..52, the range these macros use" in t for t in shown)
    assert "52\n50\n48" in shown  # the wheel strip's scale, top to bottom


def test_the_png_is_drawn_without_matplotlib_from_the_layout_of_the_figure(tmp_path):
    import subprocess
    import sys

    from PIL import Image

    from macrolab.generation.figures import DPI, macro_figure

    library = generated(12)
    path = tmp_path / "lib.json"
    library.save(path)
    script = (
        "import sys\n"
        "from macrolab.generation.figures import plot_macros\n"
        "from macrolab.generation.library import MacroLibrary\n"
        f"plot_macros(MacroLibrary.load({str(path)!r}), {str(tmp_path / 'f.png')!r})\n"
        "print('matplotlib' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"
    image = Image.open(tmp_path / "f.png").convert("RGB")
    figure = macro_figure(library)
    width, height = figure.get_size_inches()
    assert image.size == (round(width * DPI), round(height * DPI))
    pixels = np.asarray(image).reshape(-1, 3)
    colours = {tuple(p) for p in np.unique(pixels, axis=0)}
    for colour in ((0x1F, 0x77, 0xB4), (0x2C, 0xA0, 0x2C), (0xD6, 0x27, 0x28)):  # the traces
        assert colour in colours
    heading = np.asarray(image)[: round(0.3 * DPI)]
    assert (heading.min(axis=2) < 100).sum() > 50  # the title's dark text
