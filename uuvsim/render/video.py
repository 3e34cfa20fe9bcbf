"""Videos of a run: frames taken on simulated time, rendered offscreen, written as H.264 MP4.

Two ways in, one picture:

- :func:`render_result` renders a finished run from its record. The gliders of the Slocum MJCF
  are placed at the recorded poses (interpolated between samples), at the recorded depth if the
  record has one, else at a constant cruise depth, and MuJoCo renders the fleet.
- :class:`LiveRecorder` renders a run while it goes, from the simulation's ``on_tick`` hook: a
  MuJoCo plant's own model and data (true attitude, rudder and battery as simulated), or a
  kinematic plant through the same placed fleet model.

Frames are taken on simulated time: one video second shows ``seconds_per_second`` simulated
seconds, so frame ``f`` shows time ``f * seconds_per_second / fps``.

Examples
--------
>>> from uuvsim.render import RenderOptions, render_result
>>> summary = render_result(result, "out.mp4", RenderOptions(640, 360))  # doctest: +SKIP
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uuvsim.render.backend import RenderError, select_backend
from uuvsim.render.events import EventTracker

DEFAULT_VIDEO_S = 20.0  # video length when seconds_per_second is not given
MIN_DISPLAY_SPACING_M = 2.5  # a formation unit is drawn at least this long (see RenderOptions)
SEABED_BELOW_M = 6.0  # seabed this far below the deepest cruise depth in a placed fleet
SEABED_MARGIN_SPACINGS = 40.0  # the placed seabed reaches this many spacings past the track
SAND_TILE_SPACINGS = 0.5  # sand texture tile, in formation spacings (at least SAND_TILE_M)
SAND_TILE_M = 4.0
# Clipping planes and fog, as multiples of the camera's distance from what it looks at.
ZNEAR_FRACTION = 0.01
ZFAR_FRACTION = 30.0
FOG_START_FRACTION = 0.5
FOG_END_FRACTION = 4.0
# x264 shares the CPU with Mesa's software rasteriser: "veryfast" encodes at a fraction of the
# cost of "medium" for a few percent more bytes at the same quality.
X264_PRESET = "veryfast"
MAX_RUDDER = 0.45  # rad, the model's rudder range, for the cosmetic rudder of placed gliders


@dataclass(frozen=True)
class RenderOptions:
    """How a video is made.

    Parameters
    ----------
    width, height : int
        Frame size in pixels (even: H.264 with 4:2:0 chroma needs it).
    fps : float
        Video frames per second.
    camera : str
        ``follow``, ``top`` or ``chase`` (see :class:`uuvsim.render.scene.CameraRig`).
    seconds_per_second : float or None
        Simulated seconds per video second; None shows the whole run in
        :data:`DEFAULT_VIDEO_S` video seconds.
    display_scale_m : float or None
        Metres drawn per formation length unit when gliders are placed at recorded poses. None
        uses the scenario's length unit, but at least :data:`MIN_DISPLAY_SPACING_M`: the paper's
        normalised runs use 1 m units, where 1.5 m gliders at formation spacing would overlap.
        Live MuJoCo runs are always drawn at true scale.
    cruise_depth_m : float
        Depth of placed gliders when the record has no depth [m].
    trail_s : float or None
        Length of the trails in simulated seconds; None keeps the whole run.
    glider_scale : float or None
        Draw the gliders this many times larger than life (about their centres; positions are
        true). None picks a round factor from the formation spacing so that a glider is drawn
        about a quarter of the distance between a leader and its followers (24 at 141 m); the HUD
        states it when above 1.
    hud : bool
        Composite the counter, time, legend and captions.
    crf : int
        x264 constant rate factor (lower is better quality and larger).
    """

    width: int = 1280
    height: int = 720
    fps: float = 25.0
    camera: str = "follow"
    seconds_per_second: float | None = None
    display_scale_m: float | None = None
    cruise_depth_m: float = 10.0
    trail_s: float | None = None
    glider_scale: float | None = None
    hud: bool = True
    crf: int = 23

    def validated(self) -> RenderOptions:
        """Return self, or raise :class:`RenderError` naming the bad option."""
        from uuvsim.render.scene import CameraRig

        if self.width < 16 or self.height < 16 or self.width % 2 or self.height % 2:
            raise RenderError(
                f"--width/--height: expected even sizes of at least 16, got "
                f"{self.width}x{self.height}"
            )
        if not self.fps > 0:
            raise RenderError(f"--fps: expected a positive number, got {self.fps}")
        if self.seconds_per_second is not None and not self.seconds_per_second > 0:
            raise RenderError(
                f"--seconds-per-second: expected a positive number, got {self.seconds_per_second}"
            )
        if self.glider_scale is not None and not self.glider_scale > 0:
            raise RenderError(
                f"--glider-scale: expected a positive number, got {self.glider_scale}"
            )
        if self.camera not in CameraRig.MODES:
            raise RenderError(
                f"--camera: expected one of {', '.join(CameraRig.MODES)}, got '{self.camera}'"
            )
        return self


@dataclass(frozen=True)
class RenderSummary:
    """What a render produced."""

    path: Path
    frames: int
    width: int
    height: int
    fps: float
    seconds_per_second: float
    backend: str
    wall_s: float

    @property
    def render_fps(self) -> float:
        """Frames rendered, composited and encoded per wall-clock second."""
        return self.frames / self.wall_s if self.wall_s > 0 else float("nan")


def frame_count(duration_s: float, fps: float, seconds_per_second: float) -> int:
    """Frames that cover ``[0, duration_s]`` simulated seconds, both ends included."""
    return int(np.floor(duration_s * fps / seconds_per_second + 1e-9)) + 1


class VideoWriter:
    """H.264 MP4 through imageio-ffmpeg, written to a temporary file and renamed when complete.

    Parameters
    ----------
    path : path-like
        The ``.mp4`` to write.
    width, height : int
        Frame size.
    fps : float
        Frame rate.
    crf : int
        x264 constant rate factor.
    """

    def __init__(self, path, width: int, height: int, fps: float, crf: int = 23):
        import imageio_ffmpeg

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(self.path.stem + ".part" + self.path.suffix)
        self.frames = 0
        self._gen = imageio_ffmpeg.write_frames(
            str(self._tmp),
            (width, height),
            fps=fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            quality=None,
            macro_block_size=2,
            output_params=["-crf", str(crf), "-preset", X264_PRESET, "-movflags", "+faststart"],
        )
        self._gen.send(None)

    def write(self, frame: np.ndarray) -> None:
        """Append one RGB uint8 frame (height x width x 3)."""
        self._gen.send(np.ascontiguousarray(frame))
        self.frames += 1

    def close(self, keep: bool = True) -> None:
        """Finish the file; with ``keep=False`` (after an error) remove it instead."""
        if self._gen is None:
            return
        self._gen.close()
        self._gen = None
        if keep and self.frames:
            self._tmp.replace(self.path)
        else:
            self._tmp.unlink(missing_ok=True)


def _quat(heading: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) of yaw ``heading`` then pitch (positive nose up), shape (n, 4)."""
    # Body y points to port, so nose up is a negative rotation about it.
    ch, sh = np.cos(heading / 2), np.sin(heading / 2)
    cp, sp = np.cos(-pitch / 2), np.sin(-pitch / 2)
    return np.column_stack([ch * cp, -sh * sp, ch * sp, sh * cp])


class PlacedFleet:
    """The Slocum fleet model with its gliders placed at given poses (nothing is simulated).

    Parameters
    ----------
    names : list of str
        Vehicle names (MJCF prefixes).
    seabed_depth : float
        Depth of the seabed [m].
    area : array_like, shape (2, 2), optional
        ``[[xmin, ymin], [xmax, ymax]]`` [m] that the fleet covers; the seabed is centred on it.
        None: a square about the origin.
    spacing_m : float
        Typical leader-follower distance as drawn [m]: the seabed reaches
        :data:`SEABED_MARGIN_SPACINGS` of them past ``area`` (past where the fog is thick for
        any camera that frames the fleet), and its sand tiles scale with it.
    """

    def __init__(
        self,
        names: list[str],
        seabed_depth: float,
        area=None,
        spacing_m: float = MIN_DISPLAY_SPACING_M,
    ):
        import mujoco

        from uuvsim.plant.mujoco import VehicleSpec, build_fleet_spec

        self.names = list(names)
        spec = build_fleet_spec([VehicleSpec(n) for n in names], 0.05, seabed_depth)
        area = np.zeros((2, 2)) if area is None else np.asarray(area, float)
        centre = area.mean(axis=0)
        half = 0.5 * float(np.max(area[1] - area[0])) + SEABED_MARGIN_SPACINGS * spacing_m
        tile = max(SAND_TILE_M, SAND_TILE_SPACINGS * spacing_m)
        # An infinite plane stretches its texture over the view; a finite seabed with a fine
        # texture repeat shows sand passing under the fleet, the cue for its motion.
        seabed = spec.geom("seabed")
        seabed.size = [half, half, 1.0]
        seabed.pos = [centre[0], centre[1], -seabed_depth]
        spec.material("seabed").texrepeat = [half / tile] * 2
        self.seabed_half_m = half
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[m.joint(f"{n}/root").id] for n in names])
        self._rudder = np.array([m.jnt_qposadr[m.joint(f"{n}/rudder").id] for n in names])
        self.body_ids = [m.body(f"{n}/glider").id for n in names]

    def place(self, xy, depth, heading, pitch, rudder) -> None:
        """Set every glider's pose (SI; pitch positive nose up) and update kinematics."""
        import mujoco

        q = self.data.qpos
        xy = np.asarray(xy, float)
        for c in range(2):
            q[self._qadr + c] = xy[:, c]
        q[self._qadr + 2] = -np.asarray(depth, float)
        quat = _quat(np.asarray(heading, float), np.asarray(pitch, float))
        for c in range(4):
            q[self._qadr + 3 + c] = quat[:, c]
        q[self._rudder] = rudder
        # Kinematics and camera/light positions only: no dynamics for a placed fleet.
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)


class FrameComposer:
    """Renders one fleet model to frames: scene, overlays, HUD. Owns the ``mujoco.Renderer``.

    Parameters
    ----------
    model : mujoco.MjModel
        Fleet model; only its visual settings (offscreen buffer size, clipping planes, fog) are
        changed.
    names : list of str
        Vehicle names (MJCF prefixes).
    options : RenderOptions
        Size, camera and HUD.
    title : str
        Shown in the HUD.
    sample_s : float
        Formation sample time [s].
    spacing_m : float, optional
        Typical leader-follower distance as drawn [m]; it sets the glider magnification and the
        least camera distance. None estimates it from the first frame (the median distance of
        each vehicle to its nearest neighbour).
    """

    def __init__(
        self,
        model,
        names,
        options: RenderOptions,
        title: str,
        sample_s: float,
        spacing_m: float | None = None,
    ):
        select_backend()
        import mujoco

        from uuvsim.render.scene import FleetPainter

        self.options = options
        self.sample_s = sample_s
        self.spacing_m = spacing_m
        vis = model.vis
        vis.global_.offwidth = max(vis.global_.offwidth, options.width)
        vis.global_.offheight = max(vis.global_.offheight, options.height)
        self.model = model
        self.painter = FleetPainter(model, names, title)
        self.rig = None  # made with the first frame, once the fleet's scale is known
        self.scene_option = mujoco.MjvOption()
        # The altimeter's ray and the sites would clutter the picture.
        self.scene_option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False
        self._renderer = None
        self._surface_id: int | None = None

    def _ensure_rig(self, fs) -> None:
        from uuvsim.render.scene import GLIDER_LENGTH_M, CameraRig, auto_magnification

        if self.rig is not None:
            return
        if self.spacing_m is None:
            self.spacing_m = nearest_neighbour_spacing(fs.positions)
        if self.options.glider_scale is not None:
            mag = float(self.options.glider_scale)
        else:
            # Fixed for the whole video: a glider that changed size as the camera zooms would
            # read as a change of the fleet.
            mag = auto_magnification(self.spacing_m)
        self.painter.magnification = mag
        self.rig = CameraRig(
            self.options.camera,
            spacing_m=self.spacing_m,
            glider_length_m=mag * GLIDER_LENGTH_M,
            fovy_deg=float(self.model.vis.global_.fovy),
            aspect=self.options.width / self.options.height,
        )

    def _set_depth_range(self, distance: float) -> None:
        """Clipping planes and fog for a camera ``distance`` [m] from what it looks at.

        MuJoCo gives both in units of ``model.stat.extent``: znear and zfar are read with every
        scene update, the fog when the GL context is made, so the context's copy is set too.
        The fleet stays clear, what lies a few fleet sizes beyond fades into the water, and the
        far plane lies past the full fog so that the seabed never visibly ends.
        """
        extent = float(self.model.stat.extent)
        vm = self.model.vis.map
        vm.znear = ZNEAR_FRACTION * distance / extent
        vm.zfar = ZFAR_FRACTION * distance / extent
        vm.fogstart = FOG_START_FRACTION * distance / extent
        vm.fogend = FOG_END_FRACTION * distance / extent
        context = getattr(self._renderer, "_mjr_context", None)
        if context is not None:
            context.fogStart = FOG_START_FRACTION * distance
            context.fogEnd = FOG_END_FRACTION * distance

    def _ensure_renderer(self) -> None:
        import mujoco

        if self._renderer is not None:
            return
        h = self.options.height
        fonts = mujoco.mjtFontScale
        scale = (
            fonts.mjFONTSCALE_150
            if h >= 600
            else fonts.mjFONTSCALE_100
            if h >= 300
            else fonts.mjFONTSCALE_50
        )
        try:
            self._renderer = mujoco.Renderer(
                self.model,
                self.options.height,
                self.options.width,
                max_geom=20000,
                font_scale=scale,
            )
        except Exception as err:  # GL errors come as many types; report them as one
            raise RenderError(f"cannot create an offscreen renderer: {err}") from err

    def frame(self, data, fs) -> np.ndarray:
        """Render ``data`` with the overlays of ``fs`` (:class:`FrameState`), return RGB."""
        import mujoco

        self._ensure_rig(fs)
        cam = self.rig.update(fs, 1.0 / self.options.fps)
        self._set_depth_range(self.rig.distance)
        self._ensure_renderer()
        self._set_depth_range(self.rig.distance)  # again: the context now exists
        r = self._renderer
        r.update_scene(data, camera=cam, scene_option=self.scene_option)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_FOG] = True  # the water; off by default
        self._hide_surface_from_above(r.scene, cam)
        self.painter.decorate(r.scene, fs, self.rig.distance)
        img = r.render().copy()
        if self.options.hud:
            self.painter.hud(img, fs, self.sample_s)
        return img

    def _hide_surface_from_above(self, scene, cam) -> None:
        """Drop the sea surface from ``scene`` when the camera is above it.

        Seen from below, the translucent surface is the water's ceiling; seen from above (where
        a camera that frames a fleet at 100 m spacing must be) it would veil the whole picture
        and wash out the state colours.
        """
        import mujoco

        if self._surface_id is None:
            self._surface_id = mujoco.mj_name2id(
                self.model, mujoco.mjtObj.mjOBJ_GEOM, "sea_surface"
            )
        elevation = np.radians(cam.elevation)
        if self._surface_id < 0 or cam.lookat[2] - cam.distance * np.sin(elevation) <= 0.0:
            return
        for j in range(scene.ngeom):
            g = scene.geoms[j]
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid == self._surface_id:
                g.rgba[3] = 0.0

    def close(self) -> None:
        """Free the GL context (explicitly: OSMesa fails if it is left to interpreter exit)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def nearest_neighbour_spacing(positions) -> float:
    """Median horizontal distance of each vehicle to its nearest neighbour [m]."""
    p = np.asarray(positions, float)[:, :2]
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) < 2:
        return MIN_DISPLAY_SPACING_M
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    return float(max(np.median(d.min(axis=1)), 1e-3))


def formation_spacing(tree, scale_m: float) -> float:
    """Median distance of a slot from its parent slot, drawn at ``scale_m`` metres per unit.

    Parameters
    ----------
    tree : uuvsim.formation.FormationTree
        The formation (offsets in formation units).
    scale_m : float
        Metres drawn per formation unit.

    Returns
    -------
    float
        The spacing [m]; ``scale_m`` if every offset is zero (a one-slot formation).
    """
    offsets = [float(np.hypot(*s.offset[:2])) for s in tree.slots.values()]
    offsets = [d for d in offsets if d > 1e-9]
    return float(np.median(offsets) * scale_m) if offsets else float(scale_m)


def _interp_poses(q: np.ndarray, kf: float) -> np.ndarray:
    """Poses (n, 3) at fractional sample ``kf``; headings by the shorter turn."""
    m = q.shape[0]
    k0 = int(np.clip(np.floor(kf), 0, m - 1))
    k1 = min(k0 + 1, m - 1)
    a = kf - k0 if k1 > k0 else 0.0
    p0, p1 = q[k0], q[k1]
    out = p0 + a * (p1 - p0)
    dth = np.angle(np.exp(1j * (p1[:, 2] - p0[:, 2])))
    out[:, 2] = p0[:, 2] + a * dth
    # A vehicle with no pose (NaN, after it left the record) stays where it was last seen.
    bad = ~np.isfinite(out).all(axis=1)
    out[bad] = p0[bad]
    return out


def display_scale(units, options: RenderOptions) -> float:
    """Metres drawn per formation length unit for placed gliders (see :class:`RenderOptions`)."""
    if options.display_scale_m is not None:
        return float(options.display_scale_m)
    return max(float(units.length_m), MIN_DISPLAY_SPACING_M)


def _depth_track(record, m: int, cruise_depth: float) -> np.ndarray:
    depth = getattr(record, "depth", None)
    if depth is None:
        return np.full((m, len(record.names)), cruise_depth)
    d = np.asarray(depth, float)[:m]
    return np.where(np.isfinite(d), d, cruise_depth)


def render_result(result, path, options: RenderOptions | None = None, progress=None):
    """Render a finished run to an MP4 with the gliders placed at the recorded poses.

    Parameters
    ----------
    result : uuvsim.simulation.RunResult
        The run (kinematic or MuJoCo plant; only the record is used).
    path : path-like
        The ``.mp4`` to write (replaced when complete).
    options : RenderOptions, optional
        Size, rate, camera; defaults to ``RenderOptions()``.
    progress : callable, optional
        Called with the number of frames done after each frame, and once first with
        ``("total", n)`` so that a progress bar can be sized.

    Returns
    -------
    RenderSummary
        Frames written, backend, wall time.
    """
    options = (options or RenderOptions()).validated()
    rec, units = result.record, result.units
    if rec.samples < 1:
        raise RenderError("the run has no samples to render")
    duration = (rec.samples - 1) * units.sample_s
    sps = options.seconds_per_second or max(duration, units.sample_s) / DEFAULT_VIDEO_S
    n_frames = frame_count(duration, options.fps, sps)
    if progress is not None:
        progress(("total", n_frames))
    tracks = _Tracks.of(result, options)
    title = getattr(result.scenario, "name", "")
    composer = FrameComposer(
        tracks.fleet.model, rec.names, options, title, units.sample_s, tracks.spacing
    )
    tolerance = result.scenario.formation.tolerance
    tracker = EventTracker(rec.names, result.injector.specs, tolerance)
    event_video_t: list[float] = []
    writer = VideoWriter(path, options.width, options.height, options.fps, options.crf)
    t0 = time.perf_counter()
    ok = False
    try:
        fed = -1
        for f in range(n_frames):
            t = f * sps / options.fps
            kf = min(t / units.sample_s, rec.samples - 1)
            k = int(np.floor(kf + 1e-9))
            while fed < k:
                fed += 1
                new = tracker.update(fed, rec.slot[fed], rec.fault_state[fed], _worst(rec, fed))
                event_video_t.extend([f / options.fps] * len(new))
            fs = tracks.frame_state(k, kf, t, options)
            fs.events = [
                (ev, f / options.fps - tv)
                for ev, tv in zip(tracker.events, event_video_t, strict=True)
            ]
            fs.error, fs.tolerance = _worst(rec, k), tolerance
            writer.write(composer.frame(tracks.fleet.data, fs))
            if progress is not None:
                progress(f + 1)
        ok = True
    finally:
        composer.close()
        writer.close(keep=ok)
    return RenderSummary(
        Path(path),
        writer.frames,
        options.width,
        options.height,
        options.fps,
        sps,
        select_backend().name,
        time.perf_counter() - t0,
    )


@dataclass
class _Tracks:
    """A finished run's poses, depths and attitudes at display scale, and the fleet placed."""

    record: object
    sample_s: float
    q: np.ndarray  # (samples, n, 3) poses, x and y at display scale
    depth: np.ndarray  # (samples, n) m
    pitch: np.ndarray  # (samples, n) rad
    rudder: np.ndarray  # (samples, n) rad
    v0: np.ndarray | None  # (samples, 4) V0 at display scale, or None
    fleet: PlacedFleet
    spacing: float

    @classmethod
    def of(cls, result, options: RenderOptions) -> _Tracks:
        """The tracks of ``result`` as ``options`` show them."""
        rec, units = result.record, result.units
        m = rec.samples
        scale = display_scale(units, options)
        depth = _depth_track(rec, m, options.cruise_depth_m)
        spacing = formation_spacing(result.plan.tree, scale)
        q = rec.q[:m].copy()
        q[..., :2] *= scale
        xy = q[..., :2].reshape(-1, 2)
        area = np.array([np.nanmin(xy, axis=0), np.nanmax(xy, axis=0)])
        fleet = PlacedFleet(rec.names, float(np.nanmax(depth)) + SEABED_BELOW_M, area, spacing)
        w_max = float(getattr(result.plan.mpc, "w_max", np.pi / 3))
        rudder = np.clip(np.nan_to_num(rec.u[:m, :, 2]) / w_max, -1, 1) * MAX_RUDDER
        return cls(
            record=rec,
            sample_s=units.sample_s,
            q=q,
            depth=depth,
            pitch=_pitch_track(q, depth, units.sample_s),
            rudder=rudder,
            v0=_v0_track(result, m, scale, depth),
            fleet=fleet,
            spacing=spacing,
        )

    def frame_state(self, k: int, kf: float, t: float, options: RenderOptions):
        """Place the fleet at fractional sample ``kf`` (of sample ``k``) and describe the frame."""
        from uuvsim.render.scene import FrameState

        rec, q, depth = self.record, self.q, self.depth
        pose = _interp_poses(q, kf)
        z = _lerp_rows(depth, kf)
        self.fleet.place(pose[:, :2], z, pose[:, 2], _lerp_rows(self.pitch, kf), self.rudder[k])
        first = 0
        if options.trail_s is not None:
            first = max(0, int(np.ceil(kf - options.trail_s / self.sample_s)))
        trails = []
        for i in range(len(rec.names)):
            past = np.column_stack([q[first : k + 1, i, :2], -depth[first : k + 1, i]])
            past = past[np.isfinite(past).all(axis=1)]
            trails.append(np.vstack([past, [[pose[i, 0], pose[i, 1], -z[i]]]]))
        v0_now = None
        if self.v0 is not None:
            v0_now = np.append(_lerp_rows(self.v0[:, :3], kf), self.v0[k, 3])
        return FrameState(
            k=k,
            t=t,
            samples=rec.samples,
            positions=self.fleet.data.xpos[self.fleet.body_ids].copy(),
            headings=pose[:, 2].copy(),
            status=rec.fault_state[k].astype(int),
            leader=rec.leader[k].astype(int),
            slots=rec.slot[k].astype(int),
            v0=v0_now,
            trails=trails,
            injected=rec.injected[k].astype(int),
        )


def _lerp_rows(a: np.ndarray, kf: float) -> np.ndarray:
    k0 = int(np.floor(kf))
    k1 = min(k0 + 1, a.shape[0] - 1)
    w = kf - k0 if k1 > k0 else 0.0
    return a[k0] + w * (a[k1] - a[k0])


def _pitch_track(q: np.ndarray, depth: np.ndarray, sample_s: float) -> np.ndarray:
    """Pitch implied by the depth change over the distance run (level at constant depth)."""
    if q.shape[0] < 2:
        return np.zeros(depth.shape)
    dz = np.gradient(depth, axis=0)
    ds = np.hypot(*np.gradient(np.nan_to_num(q[..., :2]), axis=0).transpose(2, 0, 1))
    # Descending (depth increasing) is nose down; a glider barely moving keeps its attitude.
    return np.where(ds > 1e-6, np.arctan2(-dz, np.maximum(ds, 1e-6)), 0.0).clip(-0.7, 0.7)


def _v0_track(result, m: int, scale: float, depth: np.ndarray):
    """V0's pose per sample at display scale, at the fleet's mean depth; None if unknown."""
    poses = result.record.v0[:m]
    if not np.isfinite(poses).all():
        return None
    return np.column_stack(
        [poses[:, 0] * scale, poses[:, 1] * scale, -depth.mean(axis=1), poses[:, 2]]
    )


def _worst(record, k: int) -> float | None:
    """The largest formation error at ``k`` of the followers flying formation (units).

    None without a record of ``k`` (a recorder driven without ``Simulation.run``).
    """
    from uuvsim.render.events import worst_error

    if record is None or k >= record.samples:
        return None
    return worst_error(record.error[k], record.fault_state[k], record.leader[k])


class LiveRecorder:
    """Records a video while a simulation runs, from its ``on_tick(sim, k, t)`` hook.

    With a MuJoCo plant (``sim.plant.model`` and ``.data``) the plant itself is rendered: true
    attitudes and control surfaces. With a kinematic plant the Slocum fleet model is placed at
    the plant's poses, as :func:`render_result` does.

    Parameters
    ----------
    path : path-like
        The ``.mp4`` to write.
    options : RenderOptions, optional
        Size, rate, camera. ``seconds_per_second=None`` shows the planned mission in
        :data:`DEFAULT_VIDEO_S` video seconds.
    progress : callable, optional
        Called with the number of frames written so far after each frame.

    Notes
    -----
    ``on_tick`` may be called once per formation sample or more often (e.g. after each
    ``frame_interval_s`` of physics): every frame time passed since the last call is written.
    Called only once per sample with a sample time longer than :attr:`frame_interval_s`, frames
    repeat, so the video steps; advancing the plant in chunks of ``frame_interval_s`` and
    calling ``on_tick`` after each gives smooth motion. Call :meth:`close` when the run ends
    (also after an error: a partial video is kept).

    Examples
    --------
    >>> rec = LiveRecorder("run.mp4", RenderOptions(640, 360))  # doctest: +SKIP
    >>> result = Simulation(scenario).run(on_tick=rec.on_tick)  # doctest: +SKIP
    >>> summary = rec.close()  # doctest: +SKIP
    """

    def __init__(self, path, options: RenderOptions | None = None, progress=None):
        self.path = Path(path)
        self.options = (options or RenderOptions()).validated()
        self.progress = progress
        self._composer = None
        self._writer = None
        self._frames_due = 0
        self._trails: list[list[np.ndarray]] = []
        self._t0 = None
        self._event_t: list[float] = []

    def _setup(self, sim) -> None:
        plant, units = sim.plant, sim.units
        n = len(sim.names)
        mission_s = sim.scenario.mission.samples * units.sample_s
        self.seconds_per_second = self.options.seconds_per_second or mission_s / DEFAULT_VIDEO_S
        self.frame_interval_s = self.seconds_per_second / self.options.fps
        self._live = hasattr(plant, "model") and hasattr(plant, "data")
        tree = getattr(sim, "tree", None) or sim.plan.tree
        if self._live:
            model, self._data = plant.model, plant.data
            self._body_ids = [plant.body_id(i) for i in range(n)]
            self._scale = 1.0
            spacing = formation_spacing(tree, units.length_m)
        else:
            scale_m = display_scale(units, self.options)
            self._scale = scale_m / units.length_m
            spacing = formation_spacing(tree, scale_m)
            # The seabed under the whole planned path of V0 and where the fleet starts.
            v0 = sim.plan.virtual_leader
            pts = [v0.pose(k)[:2] for k in range(sim.scenario.mission.samples)]
            pts = np.vstack([np.array(pts, float) * scale_m, plant.poses()[:, :2] * self._scale])
            area = np.array([pts.min(axis=0), pts.max(axis=0)])
            depth = self.options.cruise_depth_m + SEABED_BELOW_M
            self._fleet = PlacedFleet(sim.names, depth, area, spacing)
            model, self._data = self._fleet.model, self._fleet.data
            self._body_ids = self._fleet.body_ids
        title = getattr(sim.scenario, "name", "")
        self._composer = FrameComposer(
            model, sim.names, self.options, title, units.sample_s, spacing
        )
        self._tolerance = sim.scenario.formation.tolerance
        self._tracker = EventTracker(sim.names, sim.injector.specs, self._tolerance)
        self._writer = VideoWriter(
            self.path, self.options.width, self.options.height, self.options.fps, self.options.crf
        )
        self._trails = [[] for _ in range(n)]
        self._last_k = -1
        self._t0 = time.perf_counter()

    def ticks_per_sample(self, sim) -> int:
        """How many ``on_tick`` calls per formation sample give one per video frame.

        A mission loop that wants smooth video advances the plant in this many equal chunks of
        the sample time and calls :meth:`on_tick` after each; 1 if frames are sparser.
        """
        mission_s = sim.scenario.mission.samples * sim.units.sample_s
        sps = self.options.seconds_per_second or mission_s / DEFAULT_VIDEO_S
        return max(1, int(np.ceil(sim.units.sample_s * self.options.fps / sps - 1e-9)))

    def on_tick(self, sim, k: int, t: float) -> None:
        """Hook for ``Simulation.run``: write every frame due up to simulated time ``t`` [s]."""
        if self._composer is None:
            self._setup(sim)
        from uuvsim.formation import effective_leader, slot_of

        n = len(sim.names)
        status = np.array([int(a.status) for a in sim.agents])
        slots = np.array([slot_of(sim.assignment, i + 1) or 0 for i in range(n)])
        if k > self._last_k:
            # Events are told per sample (what the fleet agreed at k), however often we tick.
            new = self._tracker.update(k, slots, status, _worst(getattr(sim, "record", None), k))
            self._event_t.extend([self._frames_due / self.options.fps] * len(new))
            self._last_k = k
        if self._frames_due * self.frame_interval_s > t + 1e-9:
            return  # no frame due: the loop may tick far more often than frames are taken
        # The mission's tree and V0 as the simulation holds them now (a mission update may
        # have changed them); the briefing's otherwise.
        tree = getattr(sim, "tree", None) or sim.plan.tree
        leader = np.full(n, -1)
        for i in range(n):
            found = effective_leader(tree, sim.assignment, i + 1)
            if found is not None:
                leader[i] = found[0]
        codes = {"communication": 1, "vehicle": 2}
        injected = np.array([codes.get(sim.injector.truth_state(i + 1, k), 0) for i in range(n)])
        if self._live:
            positions = sim.plant.data.xpos[self._body_ids].copy()
            headings = sim.plant.poses()[:, 2]
        else:
            poses = sim.plant.poses() * np.array([self._scale, self._scale, 1.0])
            depths = getattr(sim.plant, "depths", None)
            z = depths() if depths is not None else np.full(n, self.options.cruise_depth_m)
            self._fleet.place(poses[:, :2], z, poses[:, 2], np.zeros(n), np.zeros(n))
            positions = self._data.xpos[self._body_ids].copy()
            headings = poses[:, 2]
        for i in range(n):
            self._trails[i].append(positions[i])
        v0 = None
        virtual = getattr(sim, "flown_v0", None) or getattr(sim.plan, "virtual_leader", None)
        if virtual is not None:
            # Between samples k and k + 1: the plant has advanced part of (or all) sample k.
            ts = sim.units.sample_s
            a = float(np.clip(t / ts - k, 0.0, 1.0))
            p0, p1 = virtual.pose(k), virtual.pose(k + 1)
            p = sim.units.pose_to_si(p0 + a * (p1 - p0))
            v0 = np.array([p[0] * self._scale, p[1] * self._scale, positions[:, 2].mean(), p[2]])
        from uuvsim.render.scene import FrameState

        trails = [np.array(tr) for tr in self._trails]
        while self._frames_due * self.frame_interval_s <= t + 1e-9:
            fs = FrameState(
                k=k,
                t=self._frames_due * self.frame_interval_s,
                samples=sim.scenario.mission.samples,
                positions=positions,
                headings=headings,
                status=status,
                leader=leader,
                slots=slots,
                v0=v0,
                trails=trails,
                injected=injected,
                error=_worst(getattr(sim, "record", None), k),
                tolerance=self._tolerance,
                events=[
                    (ev, self._frames_due / self.options.fps - tv)
                    for ev, tv in zip(self._tracker.events, self._event_t, strict=True)
                ],
            )
            self._writer.write(self._composer.frame(self._data, fs))
            self._frames_due += 1
            if self.progress is not None:
                self.progress(self._frames_due)

    def close(self) -> RenderSummary | None:
        """Finish the video; return its summary (None if no frame was due)."""
        if self._composer is None:
            return None
        self._composer.close()
        self._writer.close(keep=True)
        summary = RenderSummary(
            self.path,
            self._writer.frames,
            self.options.width,
            self.options.height,
            self.options.fps,
            self.seconds_per_second,
            select_backend().name,
            time.perf_counter() - self._t0,
        )
        self._composer = None
        return summary
