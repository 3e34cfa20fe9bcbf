"""What a frame shows, drawn on top of MuJoCo's scene: states, graph, trails, labels, HUD, camera.

Overlays are geoms appended to the :class:`mujoco.MjvScene` after ``update_scene`` (and the hull
geoms of a faulty vehicle recoloured there), so the model is never edited and the same drawing
serves a fleet model placed at kinematic poses and a live MuJoCo plant. Text that must stay on
screen (counter, time, captions, legend) is composited onto the image afterwards
(:mod:`uuvsim.render.text`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from uuvsim.agent.module import AgentStatus
from uuvsim.render.events import KIND_STATE, Event
from uuvsim.render.text import draw_box, draw_text, text_size

#: Colour of each agent state (RGBA): hull tint, beacon, caption.
STATE_RGBA = {
    AgentStatus.NORMAL: (0.30, 0.90, 0.40, 1.0),
    AgentStatus.COMMUNICATION_FAULT: (1.00, 0.55, 0.00, 1.0),
    AgentStatus.VEHICLE_FAULT: (0.95, 0.08, 0.08, 1.0),
    AgentStatus.ESCAPING: (0.80, 0.30, 1.00, 1.0),
    AgentStatus.DROPPED: (0.55, 0.55, 0.55, 1.0),
}
STATE_TEXT = {
    AgentStatus.NORMAL: "normal",
    AgentStatus.COMMUNICATION_FAULT: "communication fault",
    AgentStatus.VEHICLE_FAULT: "vehicle fault",
    AgentStatus.ESCAPING: "escaping",
    AgentStatus.DROPPED: "dropped",
}
#: Identity colour of each vehicle (trails, HUD), matplotlib's tab10 as in the Fig. 6 plot.
VEHICLE_RGB = (
    (0.12, 0.47, 0.71),
    (1.00, 0.50, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.50, 0.50, 0.50),
    (0.74, 0.74, 0.13),
    (0.09, 0.75, 0.81),
)
INJECTED_TEXT = {1: "modem silent", 2: "stopped"}  # record.injected codes, before detection
INJECTED_STATE = {1: AgentStatus.COMMUNICATION_FAULT, 2: AgentStatus.VEHICLE_FAULT}
HULL_GEOMS = ("hull", "nose", "tail")  # geoms of a vehicle's MJCF tinted by its state
GLIDER_LENGTH_M = 1.5  # true length of a glider; times the magnification, the scale of symbols
FAULT_EMISSION = 0.6  # a faulty hull glows a little, so its colour survives the dim water
CAPTION_HOLD_S = 3.0  # video seconds a new event stays as the big caption
SLOTS_SHOWN = 12  # vehicles whose slots the HUD lists; a larger fleet's would not fit
GLIDER_SPACING_FRACTION = 0.25  # auto magnification: a glider drawn this share of the spacing
EVENT_LOG_LINES = 6


@dataclass
class FrameState:
    """Everything a frame shows besides the bodies themselves (SI, world frame).

    Attributes
    ----------
    k : int
        Formation sample whose states are shown.
    t : float
        Simulated time [s].
    samples : int
        Samples in the mission, for the counter.
    positions : ndarray, shape (n, 3)
        Vehicle positions [m] (centres of buoyancy).
    headings : ndarray, shape (n,)
        Headings [rad].
    status : ndarray of int, shape (n,)
        :class:`~uuvsim.agent.module.AgentStatus` of each agent.
    leader : ndarray of int, shape (n,)
        Vehicle followed: 1-based, 0 for V0, -1 for none.
    slots : ndarray of int, shape (n,)
        Slot held (0: none).
    v0 : ndarray, shape (4,), or None
        V0's position [m] and heading [rad].
    trails : list of ndarray
        Past positions of each vehicle, shape (m_i, 3).
    events : list of (Event, float)
        Events so far with their age in video seconds.
    injected : ndarray of int, shape (n,), or None
        Fault injected by the scenario (0 none, 1 communication, 2 vehicle): the truth, shown
        before (or without) the fleet detecting it.
    error : float or None
        The largest formation error of a follower flying formation [formation units].
    tolerance : float or None
        The formation's settling tolerance [formation units].
    """

    k: int
    t: float
    samples: int
    positions: np.ndarray
    headings: np.ndarray
    status: np.ndarray
    leader: np.ndarray
    slots: np.ndarray
    v0: np.ndarray | None
    trails: list[np.ndarray]
    events: list[tuple[Event, float]] = field(default_factory=list)
    injected: np.ndarray | None = None
    error: float | None = None
    tolerance: float | None = None


def _add_geom(scene: mujoco.MjvScene, kind, size, pos, rgba, mat=None, label: str = ""):
    """Append one decorative geom; silently skip when the scene is full (overlays are extras)."""
    if scene.ngeom >= scene.maxgeom:
        return None
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        g,
        kind,
        np.asarray(size, float),
        np.asarray(pos, float),
        (np.eye(3) if mat is None else np.asarray(mat, float)).ravel(),
        np.asarray(rgba, np.float32),
    )
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    if label:
        g.label = label
    scene.ngeom += 1
    return g


def _add_connector(scene, kind, width, a, b, rgba):
    if scene.ngeom >= scene.maxgeom or np.linalg.norm(np.subtract(b, a)) < 1e-6:
        return
    g = _add_geom(scene, kind, np.zeros(3), np.zeros(3), rgba)
    mujoco.mjv_connector(g, kind, width, np.asarray(a, float), np.asarray(b, float))


class FleetPainter:
    """Draws the overlays of a fleet into a scene and the HUD onto a frame.

    Parameters
    ----------
    model : mujoco.MjModel
        The fleet model (prefixed vehicles ``<name>/...``).
    names : list of str
        Vehicle names, which are also the MJCF prefixes.
    title : str
        Shown in the HUD (the scenario's name).
    """

    def __init__(self, model: mujoco.MjModel, names: list[str], title: str = ""):
        self.names = list(names)
        self.title = title
        self.hull_owner = {}  # geom id -> vehicle index, for tinting
        for i, name in enumerate(self.names):
            for g in HULL_GEOMS:
                gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{name}/{g}")
                if gid >= 0:
                    self.hull_owner[gid] = i
        # Every geom of a vehicle (hull, wings, fin, rudder, battery), for magnification.
        self.vehicle_geoms = {}
        roots = {
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{n}/glider"): i
            for i, n in enumerate(self.names)
        }
        for gid in range(model.ngeom):
            body = int(model.geom_bodyid[gid])
            while body not in roots and body > 0:
                body = int(model.body_parentid[body])
            if body in roots:
                self.vehicle_geoms[gid] = roots[body]
        self.magnification = 1.0

    # -- 3D ------------------------------------------------------------------------------------

    def decorate(self, scene: mujoco.MjvScene, fs: FrameState, camera_distance: float) -> None:
        """Tint faulty hulls; add the graph, trails, beacons with labels and V0 to ``scene``."""
        mag = self.magnification
        for j in range(scene.ngeom):
            g = scene.geoms[j]
            if g.objtype != mujoco.mjtObj.mjOBJ_GEOM:
                continue
            if mag != 1.0 and g.objid in self.vehicle_geoms:
                # Drawn larger about the vehicle's centre, like a symbol on a chart: at
                # formation spacing a true-size glider is a few pixels.
                centre = fs.positions[self.vehicle_geoms[g.objid]]
                g.pos[:] = centre + mag * (np.asarray(g.pos) - centre)
                g.size[:] = mag * np.asarray(g.size)
            if g.objid in self.hull_owner:
                s = int(fs.status[self.hull_owner[g.objid]])
                if s != AgentStatus.NORMAL:
                    g.rgba[:] = STATE_RGBA[s]
                    g.emission = FAULT_EMISSION
        # Widths grow with the camera distance so that lines keep a similar on-screen weight.
        w = max(0.02, 0.0035 * camera_distance)
        for i in range(len(self.names)):
            trail = fs.trails[i]
            if len(trail) > 1:
                rgb = VEHICLE_RGB[i % len(VEHICLE_RGB)]
                step = max(1, len(trail) // 300)  # bound the geom count on long runs
                pts = trail[::step]
                if step > 1:
                    pts = np.vstack([pts, trail[-1:]])
                for a, b in zip(pts[:-1], pts[1:], strict=True):
                    _add_connector(scene, mujoco.mjtGeom.mjGEOM_LINE, 2.0, a, b, (*rgb, 0.9))
        for i in range(len(self.names)):
            lead = int(fs.leader[i])
            if fs.status[i] == AgentStatus.DROPPED or lead < 0:
                continue
            if lead == 0:
                if fs.v0 is None:
                    continue
                target, rgba = fs.v0[:3], (0.85, 0.9, 1.0, 0.35)
            else:
                target, rgba = fs.positions[lead - 1], (1.0, 1.0, 1.0, 0.75)
                if fs.injected is not None and fs.injected[lead - 1] == 1:
                    # The leader's modem is silent: this follower flies on its last prediction.
                    rgba = STATE_RGBA[AgentStatus.COMMUNICATION_FAULT]
            if fs.status[i] != AgentStatus.NORMAL:
                rgba = (*rgba[:3], 0.3)  # still in the graph, but not keeping formation
            _add_connector(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, w, target, fs.positions[i], rgba)
        for i, name in enumerate(self.names):
            s = int(fs.status[i])
            top = fs.positions[i] + np.array([0.0, 0.0, 0.5 * GLIDER_LENGTH_M * mag])
            label = name if s == AgentStatus.NORMAL else f"{name} {STATE_TEXT[s]}"
            truth = 0 if fs.injected is None else int(fs.injected[i])
            if s == AgentStatus.NORMAL and truth:
                # Injected but not (yet) declared: f1 is short enough never to be declared.
                label = f"{name} {INJECTED_TEXT[truth]}"
                s = INJECTED_STATE[truth]
            radius = max(0.08, 0.005 * camera_distance)
            beacon = _add_geom(
                scene,
                mujoco.mjtGeom.mjGEOM_SPHERE,
                [radius, 0, 0],
                top,
                STATE_RGBA[s],
                label=label,
            )
            if beacon is not None:
                beacon.emission = FAULT_EMISSION
        if fs.v0 is not None:
            _add_geom(
                scene,
                mujoco.mjtGeom.mjGEOM_SPHERE,
                [max(0.1, 0.008 * camera_distance), 0, 0],
                fs.v0[:3],
                (0.85, 0.9, 1.0, 0.6),
            )

    # -- 2D ------------------------------------------------------------------------------------

    def hud(self, frame: np.ndarray, fs: FrameState, sample_s: float) -> None:
        """Composite counter, time, slots, legend and event captions onto ``frame``."""
        h, w = frame.shape[:2]
        # readable at 640 x 360: text no smaller than 12 px (9 px of small text is not)
        size = max(13, int(round(h / 720 * 22)))
        small = max(12, int(round(size * 0.85)))
        pad = max(3, size // 3)
        minutes, seconds = divmod(int(round(fs.t)), 60)
        hours, minutes = divmod(minutes, 60)
        clock = f"{hours}:{minutes:02d}:{seconds:02d}" if hours else f"{minutes}:{seconds:02d}"
        head = f"{self.title}   k = {fs.k} / {fs.samples - 1}   t = {clock}"
        if self.magnification > 1.05:
            head += f"   gliders x{self.magnification:.0f}"
        lines = [(head, size, (1, 1, 1))]
        order = sorted((int(s), n) for s, n in zip(fs.slots, self.names, strict=True) if s > 0)
        if fs.error is not None and fs.tolerance is not None:
            within = fs.error <= fs.tolerance
            lines.append(
                (
                    f"formation error {fs.error:.2f}  (tolerance {fs.tolerance:g})",
                    small,
                    (0.6, 1.0, 0.6) if within else (1.0, 0.85, 0.4),
                )
            )
        if order and len(order) <= SLOTS_SHOWN:
            slots = "slots  " + "  ".join(f"{s}:{n}" for s, n in order)
            lines.append((slots, small, (0.85, 0.9, 0.95)))
        self._panel(frame, pad, pad, lines, pad)
        # Legend, top right.
        legend = [
            (STATE_TEXT[s], small, STATE_RGBA[s][:3])
            for s in (
                AgentStatus.NORMAL,
                AgentStatus.COMMUNICATION_FAULT,
                AgentStatus.VEHICLE_FAULT,
                AgentStatus.ESCAPING,
            )
        ]
        lw = max(text_size(t, sz)[0] for t, sz, _ in legend) + 2 * pad
        self._panel(frame, w - lw - pad, pad, legend, pad)
        # Event log, bottom left: the newest events, recent ones bright.
        if fs.events:
            log = []
            for ev, age in fs.events[-EVENT_LOG_LINES:]:
                rgb = _caption_rgb(ev.kind)
                log.append(
                    (f"k={ev.k}  {ev.text}", small, rgb, 1.0 if age < CAPTION_HOLD_S else 0.6)
                )
            height = sum(text_size(t, sz)[1] for t, sz, _, _ in log) + 2 * pad
            self._panel(frame, pad, h - height - pad, log, pad)
            newest, age = fs.events[-1]
            if age < CAPTION_HOLD_S:
                big = int(round(size * 1.3))
                tw, th = text_size(newest.text, big)
                x, y = (w - tw) // 2, int(h * 0.24)  # below the panels at the top
                rgb = _caption_rgb(newest.kind)
                fade = min(1.0, 3.0 * (CAPTION_HOLD_S - age) / CAPTION_HOLD_S)
                draw_box(
                    frame, x - pad, y - pad, tw + 2 * pad, th + 2 * pad, (0, 0, 0), 0.55 * fade
                )
                draw_text(frame, newest.text, x, y, big, rgb, fade)

    @staticmethod
    def _panel(frame, x, y, lines, pad) -> None:
        sizes = [text_size(line[0], line[1]) for line in lines]
        width = max(s[0] for s in sizes) + 2 * pad
        height = sum(s[1] for s in sizes) + 2 * pad
        draw_box(frame, x, y, width, height, (0.0, 0.03, 0.06), 0.55)
        cy = y + pad
        for line, (_, lh) in zip(lines, sizes, strict=True):
            text, sz, rgb = line[:3]
            alpha = line[3] if len(line) > 3 else 1.0
            draw_text(frame, text, x + pad, cy, sz, rgb, alpha)
            cy += lh


def _caption_rgb(kind: str) -> tuple:
    """A caption's colour: its state's, light blue for a rearrangement, green once formed."""
    if kind == "rearranged":
        return (0.55, 0.85, 1.0)
    if kind == "formed":
        return (0.6, 1.0, 0.6)
    return STATE_RGBA[KIND_STATE[kind]][:3]


def auto_magnification(spacing_m: float) -> float:
    """How much larger than life to draw gliders so that they read at formation spacing.

    A glider is drawn about :data:`GLIDER_SPACING_FRACTION` (a quarter) of the distance between
    a leader and its followers: large enough to see its wings and colour from a camera that
    frames the whole fleet, small enough that neighbours seldom seem to touch. Never below 1,
    rounded to a whole number (to two significant digits above 100) so that the HUD can state
    it.

    Parameters
    ----------
    spacing_m : float
        Typical leader-follower distance as drawn [m].

    Returns
    -------
    float
        The magnification.

    Examples
    --------
    >>> auto_magnification(141.4), auto_magnification(5.6), auto_magnification(1414.0)
    (24.0, 1.0, 240.0)
    """
    mag = GLIDER_SPACING_FRACTION * float(spacing_m) / GLIDER_LENGTH_M
    if mag <= 1.0:
        return 1.0
    digits = max(0, int(np.floor(np.log10(mag))) - 1)
    return float(np.round(mag, -digits))


class CameraRig:
    """A free camera that frames the fleet, smoothed over video time.

    Every distance is set by the fleet's own lengths (its spread, its formation spacing and the
    drawn glider length), so the picture is the same whether a formation unit is 1 m or 1 km.

    Parameters
    ----------
    mode : str
        ``follow`` (behind and above the fleet, along V0's heading), ``top`` (straight down,
        north up) or ``chase`` (close behind the formation's lead vehicle).
    tau_s : float
        Smoothing time constant [video s]: the camera eases rather than jumps.
    spacing_m : float
        Typical leader-follower distance as drawn [m]: the least the camera frames.
    glider_length_m : float
        A glider's drawn length (true length times the magnification) [m].
    fovy_deg : float
        Vertical field of view of the free camera [deg] (the model's ``visual/global/fovy``).
    aspect : float
        Frame width over height.
    """

    MODES = ("follow", "top", "chase")
    ELEVATION = {"follow": -40.0, "top": -89.5, "chase": -14.0}
    #: the follow camera looks this far off the direction of travel: from straight behind, a
    #: wedge is seen edge-on and its ranks overlap
    FOLLOW_OFFSET_DEG = 35.0
    MARGIN = 1.15  # the fleet spans at most 1 / MARGIN of the frame's width
    MARGIN_UP = 1.6  # and of its height: the HUD takes strips at the top and the bottom

    def __init__(
        self,
        mode: str = "follow",
        tau_s: float = 0.4,
        spacing_m: float = 4.0,
        glider_length_m: float = GLIDER_LENGTH_M,
        fovy_deg: float = 45.0,
        aspect: float = 16 / 9,
    ):
        if mode not in self.MODES:
            raise ValueError(f"camera must be one of {self.MODES}, got '{mode}'")
        self.mode = mode
        self.tau_s = tau_s
        self.spacing_m = float(spacing_m)
        self.glider_length_m = float(glider_length_m)
        self.tan_half = float(np.tan(np.radians(fovy_deg) / 2))
        self.aspect = float(aspect)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._state: np.ndarray | None = None  # lookat x, y, z, distance, azimuth (unwrapped)

    def fit(self, points: np.ndarray, azimuth_deg: float) -> tuple[np.ndarray, float]:
        """Lookat [m] and distance [m] that frame ``points`` (m, 3) seen along ``azimuth_deg``.

        The lookat is the middle of the points' extent across and along the view; the distance
        is the least at which every point, widened by a drawn glider, projects inside the frame
        shrunk by :attr:`MARGIN` across and :attr:`MARGIN_UP` up and down (where the HUD sits),
        with the perspective of the camera's elevation. The frame never shows less than one
        formation spacing about the lookat.
        """
        az, el = np.radians(azimuth_deg), np.radians(self.ELEVATION[self.mode])
        forward = np.array([np.cos(az), np.sin(az), 0.0])
        right = np.array([np.sin(az), -np.cos(az), 0.0])
        view = np.array([np.cos(el) * forward[0], np.cos(el) * forward[1], np.sin(el)])
        up = np.cross(right, view)
        a, b = points @ right, points @ forward
        mid = 0.5 * (a.min() + a.max()) * right + 0.5 * (b.min() + b.max()) * forward
        lookat = np.array([mid[0], mid[1], points[:, 2].mean()])
        rel = points - lookat
        # Four points a spacing away about the lookat keep the least frame.
        s = self.spacing_m
        ring = np.array([s * right, -s * right, s * forward, -s * forward])
        rel = np.vstack([rel, ring])
        kx = self.tan_half * self.aspect / self.MARGIN
        ky = self.tan_half / self.MARGIN_UP
        depth = rel @ view
        pad = self.glider_length_m
        need_x = (np.abs(rel @ right) + pad) / kx - depth
        need_y = (np.abs(rel @ up) + pad) / ky - depth
        return lookat, float(max(need_x.max(), need_y.max(), 2.0 * pad))

    def target(self, fs: FrameState) -> np.ndarray:
        """Unsmoothed lookat, distance and azimuth [deg] for this frame."""
        alive = fs.status != AgentStatus.DROPPED
        pts = fs.positions[alive] if np.any(alive) else fs.positions
        if fs.v0 is not None:
            heading = float(fs.v0[3])
        else:
            heading = float(np.arctan2(np.sin(fs.headings).mean(), np.cos(fs.headings).mean()))
        if self.mode in ("follow", "top"):
            azimuth = (
                float(np.degrees(heading)) + self.FOLLOW_OFFSET_DEG
                if self.mode == "follow"
                else 90.0
            )
            lookat, dist = self.fit(pts, azimuth)
            return np.array([*lookat, dist, azimuth])
        lead = np.where((fs.slots == 1) & alive)[0]
        i = int(lead[0]) if lead.size else int(np.argmax(alive))
        ahead = np.array([np.cos(fs.headings[i]), np.sin(fs.headings[i]), 0.0])
        look = fs.positions[i] + 1.5 * self.glider_length_m * ahead
        return np.array([*look, 6.0 * self.glider_length_m, np.degrees(fs.headings[i])])

    def update(self, fs: FrameState, dt_video: float) -> mujoco.MjvCamera:
        """Move the camera toward this frame's target and return it."""
        goal = self.target(fs)
        if self._state is None:
            self._state = goal
        else:
            # Unwrap the azimuth toward the current one so the camera turns the short way.
            goal[4] = self._state[4] + (goal[4] - self._state[4] + 180.0) % 360.0 - 180.0
            a = 1.0 - np.exp(-dt_video / self.tau_s)
            self._state = self._state + a * (goal - self._state)
        c = self.camera
        c.lookat[:] = self._state[:3]
        c.distance = self._state[3]
        c.azimuth = self._state[4]
        c.elevation = self.ELEVATION[self.mode]
        return c

    @property
    def distance(self) -> float:
        """Current camera distance [m]."""
        return float(self.camera.distance)
