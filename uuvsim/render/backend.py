"""Choosing the headless OpenGL backend for :class:`mujoco.Renderer`: EGL first, then OSMesa.

MuJoCo's Python bindings read ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and PyOpenGL
binds its platform (``PYOPENGL_PLATFORM``) on its first import; neither can be switched inside a
process afterwards. So a backend cannot be tried in-process and dropped if it fails: each
candidate is probed in a short-lived child process that creates a tiny renderer and draws one
frame, and the first that works is set in this process's environment before any GL is loaded.

A ``MUJOCO_GL`` already set by the user is honoured as it is (not probed): the user asked for it.

Examples
--------
>>> choice = select_backend()  # doctest: +SKIP
>>> choice.describe()  # doctest: +SKIP
'egl (probed: egl works)'
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass, field

from uuvsim.errors import UserError

#: Headless backends, in the order they are tried: EGL (GPU or Mesa), then OSMesa (software).
CANDIDATES = ("egl", "osmesa")
PROBE_TIMEOUT_S = 60.0  # a cold import of mujoco and a first Mesa context can take seconds

# Runs in the child: one 16x16 frame of an empty world must come back.
_PROBE = (
    "import mujoco\n"
    'm = mujoco.MjModel.from_xml_string(\'<mujoco><worldbody><light pos="0 0 1"/>'
    '<geom size="1 1 .1" type="box"/></worldbody></mujoco>\')\n'
    "d = mujoco.MjData(m)\n"
    "mujoco.mj_forward(m, d)\n"
    "r = mujoco.Renderer(m, 16, 16)\n"
    "r.update_scene(d)\n"
    "assert r.render().shape == (16, 16, 3)\n"
    "r.close()\n"
)


class RenderError(UserError):
    """Rendering is not possible here (no working OpenGL backend) or was asked for wrongly."""


@dataclass(frozen=True)
class BackendChoice:
    """The OpenGL backend in use and how it was chosen.

    Attributes
    ----------
    name : str
        The ``MUJOCO_GL`` value: ``"egl"``, ``"osmesa"``, or whatever the user set.
    source : str
        ``"environment"`` (set by the user) or ``"probed"``.
    failures : dict of str to str
        Backends tried before it, with the last line of their error.
    """

    name: str
    source: str
    failures: dict[str, str] = field(default_factory=dict)

    def describe(self) -> str:
        """One line for the CLI: which backend, and why."""
        if self.source == "environment":
            return f"{self.name} (MUJOCO_GL from the environment)"
        tried = "".join(f"{k} failed: {v}; " for k, v in self.failures.items())
        return f"{self.name} (probed: {tried}{self.name} works)"


_chosen: BackendChoice | None = None


def probe_backend(name: str, timeout: float = PROBE_TIMEOUT_S) -> str | None:
    """Try backend ``name`` in a child process.

    Parameters
    ----------
    name : str
        A ``MUJOCO_GL`` value.
    timeout : float
        Seconds to wait for the child.

    Returns
    -------
    str or None
        None if a frame was rendered, else the last line of the child's error.
    """
    env = dict(os.environ, MUJOCO_GL=name, PYOPENGL_PLATFORM=name)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        return f"no frame within {timeout:g} s"
    if proc.returncode == 0:
        return None
    lines = [ln.strip() for ln in proc.stderr.splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit code {proc.returncode}"


def select_backend(candidates: tuple[str, ...] = CANDIDATES) -> BackendChoice:
    """Choose the OpenGL backend once per process and set it in the environment.

    Parameters
    ----------
    candidates : tuple of str
        Backends to probe, in order, when ``MUJOCO_GL`` is not set.

    Returns
    -------
    BackendChoice
        The backend in use.

    Raises
    ------
    RenderError
        If no candidate can render, or if ``mujoco`` was already imported with another backend
        bound (then the choice cannot take effect in this process).
    """
    global _chosen
    if _chosen is not None:
        return _chosen
    preset = os.environ.get("MUJOCO_GL", "").strip().lower()
    if preset:
        _chosen = BackendChoice(preset, "environment")
        return _chosen
    failures: dict[str, str] = {}
    for name in candidates:
        error = probe_backend(name)
        if error is None:
            _activate(name)
            _chosen = BackendChoice(name, "probed", failures)
            return _chosen
        failures[name] = error
    detail = "; ".join(f"{k}: {v}" for k, v in failures.items())
    raise RenderError(
        f"no headless OpenGL backend works ({detail}); install Mesa's EGL (libegl1) or "
        "OSMesa (libosmesa6), or set MUJOCO_GL"
    )


def _activate(name: str) -> None:
    """Make ``name`` the backend of this process, also if ``mujoco`` is already imported."""
    os.environ["MUJOCO_GL"] = name
    os.environ.setdefault("PYOPENGL_PLATFORM", name)
    if os.environ["PYOPENGL_PLATFORM"] != name:
        raise RenderError(
            f"PYOPENGL_PLATFORM={os.environ['PYOPENGL_PLATFORM']} conflicts with MUJOCO_GL={name};"
            " unset PYOPENGL_PLATFORM or set both"
        )
    gl = sys.modules.get("mujoco.rendering.classic.gl_context")
    if gl is None:
        return  # mujoco not imported yet: it will read MUJOCO_GL itself
    if getattr(gl, "_MUJOCO_GL", None) == name:
        return
    # mujoco was imported before the choice (it read an empty MUJOCO_GL and bound GLFW, which
    # needs a display). Renderer looks the context class up on this module when it is built,
    # so binding the probed backend's class here takes effect for every later Renderer.
    if name == "egl":
        from mujoco.egl import GLContext
    elif name == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        raise RenderError(f"cannot switch to MUJOCO_GL={name} after mujoco was imported")
    gl.GLContext = GLContext
