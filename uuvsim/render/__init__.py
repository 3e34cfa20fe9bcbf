"""Videos of formation recovery, rendered offscreen with MuJoCo (EGL, else OSMesa).

- :func:`render_result` — a finished run to MP4, gliders placed at the recorded poses.
- :class:`LiveRecorder` — a run to MP4 while it goes, from ``Simulation.run``'s ``on_tick``.
- :func:`select_backend` — the headless OpenGL backend, chosen once per process.

``mujoco`` is imported only when something is rendered, so that the backend can be chosen first.
"""

from uuvsim.render.backend import BackendChoice, RenderError, select_backend
from uuvsim.render.video import (
    LiveRecorder,
    RenderOptions,
    RenderSummary,
    frame_count,
    render_result,
)

__all__ = [
    "BackendChoice",
    "LiveRecorder",
    "RenderError",
    "RenderOptions",
    "RenderSummary",
    "frame_count",
    "render_result",
    "select_backend",
]
