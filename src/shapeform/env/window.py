"""``render_mode="human"``: the grid shown in a matplotlib window, at a fixed frame rate.

The window opens on the first frame and is reused. With a non-interactive backend
(``Agg``, as on a machine without a display) the frame is still drawn, to the figure's
canvas, and nothing waits: there is no one to watch it.
"""

from __future__ import annotations

import time

import numpy as np

NON_INTERACTIVE = ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")
"""matplotlib's backends that draw to files or buffers, not to a screen."""


class Window:
    """Shows ``uint8[H, W, 3]`` frames, at most ``fps`` a second."""

    def __init__(self, fps: float, title: str) -> None:
        self.fps = float(fps)
        self.title = title
        self._figure = None
        self._image = None
        self._next = 0.0

    def show(self, frame: np.ndarray) -> None:
        # pyplot picks its backend when first imported: only when a window is wanted
        import matplotlib.pyplot as plt

        if self._figure is None or not plt.fignum_exists(self._figure.number):
            self._figure, axes = plt.subplots(num=self.title)
            axes.set_axis_off()
            self._image = axes.imshow(frame, interpolation="nearest")
            self._figure.tight_layout()
        else:
            self._image.set_data(frame)
        if plt.get_backend().lower() in NON_INTERACTIVE:
            self._figure.canvas.draw()
            return
        plt.show(block=False)
        now = time.perf_counter()
        plt.pause(max(self._next - now, 1e-3))  # draws the frame and runs the GUI loop
        self._next = max(now, self._next) + 1.0 / self.fps

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None
