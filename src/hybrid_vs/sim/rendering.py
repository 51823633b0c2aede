"""Rendering the simulated sensors, inline or in worker processes.

Each camera is always rendered by the same worker with its own noise generator seeded from
(seed, camera index), so frames are the same for a seed whatever the timing. With
``workers >= 1`` the frames are rendered in other processes while the physics runs on.

Two renderers draw the same meshes (TinyRenderer's own tessellation, see
:mod:`hybrid_vs.sim.scene_mesh`): ``gl`` rasterises them with OpenGL on the CPU
(:mod:`hybrid_vs.sim.gl_render`), ``tinyrenderer`` asks pybullet's TinyRenderer (the reference,
slower: bench/bench_render.py). A world that holds a mesh file or a texture (the calibration targets) is drawn
by TinyRenderer whichever is chosen.
"""
from __future__ import annotations

import logging
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any, Optional

import cv2
import numpy as np
import pybullet as pb

from hybrid_vs.sim import camera_models as cm
from hybrid_vs.sim import scene_mesh
from hybrid_vs.sim.errors import stream_rng
from hybrid_vs.sim.frame_slots import SLOTS, FrameHeader, FrameSlots
from hybrid_vs.sim.gl_render import DEFAULT_LIGHT_DIRECTION
from hybrid_vs.sim.highlight import specular_lobe
from hybrid_vs.sim.image_motion import blur_along_flow, camera_flow, image_flow, move_body_colour
from hybrid_vs.sim.kinect_model import KinectErrors
from hybrid_vs.sim.shadows import FixedShadowGrid, LightView, light_view, shade
from hybrid_vs.sim.stereo_model import StereoErrors
from hybrid_vs.sim.world import SceneSnapshot, SimWorld

RENDERERS = ("gl", "tinyrenderer")
_LIGHT_WORLD = np.asarray(DEFAULT_LIGHT_DIRECTION, dtype=float) / np.linalg.norm(DEFAULT_LIGHT_DIRECTION)
_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CameraSpec:
    """One simulated camera: ``kind`` is 'kinect' or 'stereo'; noise is its model's parameters."""

    name: str
    kind: str
    index: int
    intrinsics: cm.PinholeIntrinsics
    near_m: float
    far_m: float
    color_noise_sigma: float
    noise: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)   # the active error sources (hybrid_vs.sim.errors)
    # the intrinsics the camera really has, when they differ from those its camera_info gives
    true_intrinsics: Optional[cm.PinholeIntrinsics] = None

    @property
    def drawn(self) -> cm.PinholeIntrinsics:
        """The intrinsics the images are made with (the camera's own)."""
        return self.true_intrinsics if self.true_intrinsics is not None else self.intrinsics


@dataclass
class Frame:
    """A rendered frame: bgr (H, W, 3) uint8 and, for a Kinect, depth_mm (H, W) uint16, for the
    stereo sensor, disparity (H, W) float32 (0 = invalid)."""

    camera: str
    capture_time: float
    bgr: np.ndarray
    depth_mm: Optional[np.ndarray] = None
    disparity: Optional[np.ndarray] = None
    render_s: float = 0.0  # wall time the renderer spent on it


@dataclass(frozen=True)
class WorldSpec:
    """The arguments that build an identical SimWorld in another process."""

    kwargs: dict

    def build(self, layer: str = "all") -> SimWorld:
        return SimWorld(**{**self.kwargs, "layer": layer})


class WorldDrawer:
    """Draws pybullet worlds with one renderer (``gl`` or ``tinyrenderer``): ``(bgr, z_m, seg)``
    as :func:`hybrid_vs.sim.camera_models.render` returns them. The GL meshes of a world are
    built on its first frame and again whenever its number of bodies changes."""

    def __init__(self, renderer: str = "gl", gl_threads: int = 0) -> None:
        if renderer not in RENDERERS:
            raise ValueError(f"renderer: {renderer!r} is not one of {', '.join(RENDERERS)}")
        self.renderer = renderer
        self.gl_threads = int(gl_threads)
        self._gl: dict[int, tuple[int, Any]] = {}   # client -> (number of bodies, GLRenderer or None)

    def _gl_for(self, client: int) -> Any:
        bodies = pb.getNumBodies(physicsClientId=client)
        cached = self._gl.get(client)
        if cached is not None and cached[0] == bodies:
            return cached[1]
        if cached is not None and cached[1] is not None:
            cached[1].release()
        try:
            shapes = scene_mesh.scene_shapes(client)
        except scene_mesh.UnsupportedScene as err:
            _log.info("pybullet client %d is drawn by TinyRenderer: %s", client, err)
            self._gl[client] = (bodies, None)
            return None
        from hybrid_vs.sim.gl_render import GLRenderer
        gl = GLRenderer(shapes, threads=self.gl_threads)
        self._gl[client] = (bodies, gl)
        return gl

    def draw(self, client: int, intr: cm.PinholeIntrinsics, world_T_optical: np.ndarray, near_m: float,
             far_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The perfect image of pybullet client ``client`` seen from ``world_T_optical`` (4x4)."""
        gl = self._gl_for(client) if self.renderer == "gl" else None
        if gl is None:
            return cm.render(client, intr, world_T_optical, near_m, far_m, need_segmentation=True)
        return gl.render(scene_mesh.link_frames(client, gl.shapes), intr, world_T_optical, near_m, far_m)

    def depth(self, client: int, intr: cm.PinholeIntrinsics, world_T_optical: np.ndarray, near_m: float,
              far_m: float) -> np.ndarray:
        """The optical-axis depth (m, ``far_m`` where nothing is seen) alone, as :meth:`draw`'s."""
        gl = self._gl_for(client) if self.renderer == "gl" else None
        if gl is None:
            return cm.render(client, intr, world_T_optical, near_m, far_m, need_segmentation=True)[1]
        return gl.render(scene_mesh.link_frames(client, gl.shapes), intr, world_T_optical, near_m, far_m,
                         colour=False)[1]

    def forget(self, client: int) -> None:
        """Release what was built for ``client`` (before it disconnects)."""
        cached = self._gl.pop(client, None)
        if cached is not None and cached[1] is not None:
            cached[1].release()

    def close(self) -> None:
        for client in list(self._gl):
            self.forget(client)


class ImageErrors:
    """The real cell's errors of a camera's colour image: the light's slow drift and the
    auto-exposure's per-frame wobble (a gain), and for a Kinect the colour-to-depth registration
    error (a fixed sub-pixel shift of the colour, drawn per build). Identity when both are off."""

    def __init__(self, spec: CameraSpec, build_seed: int, seed: int) -> None:
        light = spec.errors.get("lighting")
        self.gain_amplitude = light["gain_amplitude"] if light else 0.0
        self.period_s = light["period_s"] if light else 1.0
        self.frame_sigma = light["frame_sigma"] if light else 0.0
        self.phase = float(stream_rng(build_seed, "lighting", spec.index).uniform(0.0, 2.0 * np.pi))
        self._rng = stream_rng(seed, "lighting", spec.index)
        reg = spec.errors.get("kinect_registration") if spec.kind == "kinect" else None
        self.shift_px = (stream_rng(build_seed, "kinect_registration", spec.index).normal(0.0, reg["sigma_px"], 2)
                         if reg else np.zeros(2))
        kinect = spec.kind == "kinect"
        self.max_offset_s = spec.errors.get("color_depth_offset", {}).get("max_offset_s", 0.0) if kinect else 0.0
        self.exposure_s = spec.errors.get("motion_blur", {}).get("exposure_s", 0.0) if kinect else 0.0
        self._offset_rng = stream_rng(seed, "color_depth_offset", spec.index)
        stereo = spec.kind == "stereo"
        self.stereo_exposure_s = spec.errors.get("stereo_motion_blur", {}).get("exposure_s", 0.0) if stereo else 0.0
        highlight = spec.errors.get("color_specular")
        self.highlight_peak = highlight["peak_fraction"] if highlight else 0.0
        self.highlight_exponent = highlight["exponent"] if highlight else 1.0

    @property
    def moves_bodies(self) -> bool:
        """Whether the colour of a moving body is displaced or smeared."""
        return self.max_offset_s > 0.0 or self.exposure_s > 0.0

    def move_bodies(self, bgr: np.ndarray, seg: np.ndarray, intr: cm.PinholeIntrinsics,
                    world_T_optical: np.ndarray, motion: tuple, background: Optional[np.ndarray]) -> np.ndarray:
        """The colour capture's own instant and exposure: each moving body of ``motion``
        ((body id, position m, velocity m/s) in the world) displaced by its image motion over this
        frame's colour-to-depth offset (drawn in [-max_offset_s, max_offset_s]) and smeared over
        the exposure."""
        offset = float(self._offset_rng.uniform(-self.max_offset_s, self.max_offset_s)) if self.max_offset_s else 0.0
        for body, position, velocity in motion:
            flow = image_flow(intr, world_T_optical, position, velocity)
            bgr = move_body_colour(bgr, seg, int(body), flow, offset, self.exposure_s, background)
        return bgr

    def add_highlight(self, bgr: np.ndarray, z_m: np.ndarray, glossy: Optional[np.ndarray],
                      intr: cm.PinholeIntrinsics, light_optical: np.ndarray,
                      lit: Optional[np.ndarray] = None) -> np.ndarray:
        """The lamp's reflection on the glossy pixels: toward white by ``peak_fraction`` times the
        specular lobe, where the light reaches (``lit``, the lit fraction; None: everywhere)."""
        if self.highlight_peak <= 0.0 or glossy is None:
            return bgr
        lobe = specular_lobe(z_m, glossy, intr, light_optical, self.highlight_exponent)
        if lobe is None:
            return bgr
        box, weight = lobe
        if lit is not None:
            weight = weight * (lit[box] >= 0.999)
        out = bgr.copy()
        patch = out[box].astype(np.float32)
        a = (self.highlight_peak * weight).astype(np.float32)[..., None]
        out[box] = np.clip(patch + (255.0 - patch) * a + 0.5, 0, 255).astype(np.uint8)
        return out

    def blur_own_motion(self, bgr: np.ndarray, z_m: np.ndarray, seg: np.ndarray, intr: cm.PinholeIntrinsics,
                        world_T_optical: np.ndarray, motion: tuple,
                        camera_velocity: Optional[tuple]) -> np.ndarray:
        """The wrist camera's exposure: each pixel smeared by its image motion (the camera's own
        velocity ``camera_velocity``, (linear m/s, angular rad/s) in the world, over the depth
        ``z_m``, plus each moving body of ``motion``) over ``stereo_motion_blur.exposure_s``."""
        if self.stereo_exposure_s <= 0.0:
            return bgr
        rot = np.asarray(world_T_optical, dtype=float)[:3, :3]
        linear, angular = (np.zeros(3), np.zeros(3)) if camera_velocity is None else camera_velocity
        bodies = tuple((((seg & 0xFFFFFF) == int(body)) & (seg >= 0), rot.T @ np.asarray(velocity, dtype=float))
                       for body, _position, velocity in motion if np.any(np.asarray(velocity) != 0.0))
        if not bodies and not np.any(np.asarray(linear) != 0.0) and not np.any(np.asarray(angular) != 0.0):
            return bgr
        flow = camera_flow(intr, z_m, rot.T @ np.asarray(linear, dtype=float),
                           rot.T @ np.asarray(angular, dtype=float), bodies)
        return blur_along_flow(bgr, flow, self.stereo_exposure_s)

    def gain(self, capture_time: float) -> float:
        """The brightness factor at ``capture_time`` (s); draws the frame's wobble."""
        g = 1.0 + self.gain_amplitude * np.sin(2.0 * np.pi * capture_time / self.period_s + self.phase)
        if self.frame_sigma > 0.0:
            g += float(self._rng.normal(0.0, self.frame_sigma))
        return float(g)

    def apply(self, bgr: np.ndarray, capture_time: float) -> np.ndarray:
        """The colour image as published (``bgr`` itself when nothing applies)."""
        out = bgr
        if np.any(self.shift_px != 0.0):
            m = np.array([[1.0, 0.0, self.shift_px[0]], [0.0, 1.0, self.shift_px[1]]])
            out = cv2.warpAffine(out, m, (bgr.shape[1], bgr.shape[0]), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_REPLICATE)
        if self.gain_amplitude > 0.0 or self.frame_sigma > 0.0:
            out = cv2.convertScaleAbs(out, alpha=self.gain(capture_time))
        return out


def stereo_params(spec: CameraSpec) -> "cm.StereoParams":
    """The stereo model's parameters of a camera spec (its focal length from the intrinsics)."""
    return cm.StereoParams.from_dict({"f_px": spec.intrinsics.fx, **spec.noise})


class CameraRenderer:
    """Renders the cameras it owns and applies their sensor models.

    The stereo sensor moves with the arm, so it is drawn whole, in a world with every layer.
    The Kinects are fixed: the static layer is drawn once per Kinect (the background) and each
    frame draws only the dynamic layer (arm, props, person) and composites it by depth. Inline
    (``world`` given), everything is drawn in that world.
    """

    def __init__(self, world_spec: WorldSpec, cameras: list[CameraSpec], seed: int,
                 world: SimWorld | None = None, renderer: str = "gl", gl_threads: int = 0) -> None:
        self.world_spec = world_spec
        self.drawer = WorldDrawer(renderer, gl_threads)
        build_seed = world.build_seed if world is not None else int(world_spec.kwargs["mount_error"]["seed"])
        self.cameras = {c.name: c for c in cameras}
        self._inline = world is not None
        self.worlds: dict[str, SimWorld] = {}
        if world is not None:
            self.worlds["all"] = world
        else:
            kinds = {c.kind for c in cameras}
            if "stereo" in kinds:
                self.worlds["all"] = world_spec.build()
            if "kinect" in kinds:
                self.worlds["dynamic"] = world_spec.build(layer="dynamic")
        self._backgrounds: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        # A sensor's systematic errors are part of the cell as built (build_seed); the per-frame
        # noise follows the run's seed.
        self.rngs = {c.name: np.random.default_rng([seed, c.index]) for c in cameras}
        self.models: dict[str, Any] = {}
        self.images: dict[str, ImageErrors] = {}
        for c in cameras:
            built = np.random.default_rng([build_seed, c.index])
            if c.kind == "kinect":
                noise = dict(c.noise)
                if "kinect_flying_pixels" in c.errors:
                    noise["edge_dropout_prob"] = c.errors["kinect_flying_pixels"]["edge_dropout_prob"]
                model = cm.KinectDepthModel(c.drawn, cm.KinectNoiseParams.from_dict(noise), built,
                                            KinectErrors.from_sources(c.errors,
                                                                      stream_rng(build_seed, "kinect", c.index)))
            else:
                model = cm.StereoDisparityModel(stereo_params(c), built, StereoErrors.from_sources(c.errors))
            model.reseed_noise(self.rngs[c.name])
            self.models[c.name] = model
            self.images[c.name] = ImageErrors(c, build_seed, seed)
        any_world = next(iter(self.worlds.values()))
        self.glossy_ids = np.array(any_world.glossy_body_ids(), dtype=np.int64)
        shadows = next((c.errors["shadows"] for c in cameras if "shadows" in c.errors), None)
        self._light: Optional[LightView] = (
            light_view(_LIGHT_WORLD, np.zeros(3), shadows["half_extent_m"], int(round(shadows["map_px"])))
            if shadows else None)
        self._static_light: Optional[np.ndarray] = None
        self._shadow_grids: dict[str, FixedShadowGrid] = {}   # a fixed Kinect's background, once
        self._light_maps: dict[tuple[str, float], np.ndarray] = {}

    def _world_for(self, spec: CameraSpec) -> SimWorld:
        if self._inline or spec.kind == "stereo":
            return self.worlds["all"]
        return self.worlds["dynamic"]

    def _background(self, spec: CameraSpec, world_T_optical: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if spec.name not in self._backgrounds:
            static = self.world_spec.build(layer="static")
            self._backgrounds[spec.name] = self.drawer.draw(static.client, spec.drawn, world_T_optical,
                                                            spec.near_m, spec.far_m)
            self.drawer.forget(static.client)
            static.close()
        return self._backgrounds[spec.name]

    def _draw(self, spec: CameraSpec, world_T_optical: np.ndarray,
              snapshot: SceneSnapshot | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        world = self._world_for(spec)
        if snapshot is not None and not self._inline:
            world.apply_snapshot(snapshot)
        bgr, z_m, seg = self.drawer.draw(world.client, spec.drawn, world_T_optical, spec.near_m, spec.far_m)
        if self._inline or spec.kind == "stereo":
            return bgr, z_m, seg
        bg_bgr, bg_z, bg_seg = self._background(spec, world_T_optical)
        front = cv2.compare(z_m, bg_z, cv2.CMP_LT)
        out_bgr, out_z = bg_bgr.copy(), bg_z.copy()
        out_seg = np.full(seg.shape, -1, dtype=seg.dtype)
        cv2.copyTo(bgr, front, out_bgr)
        cv2.copyTo(z_m, front, out_z)
        cv2.copyTo(seg, front, out_seg)
        return out_bgr, out_z, out_seg

    def _light_depth(self, spec: CameraSpec, capture_time: float) -> np.ndarray:
        """The shadow map at ``capture_time`` (the snapshot already applied): drawn in the
        camera's world; a fixed Kinect's dynamic layer is composited over the static layer's map,
        drawn once, as its image is."""
        view = self._light
        assert view is not None
        composite = not (self._inline or spec.kind == "stereo")
        key = ("dynamic" if composite else "all", round(capture_time, 9))
        if key not in self._light_maps:
            if len(self._light_maps) > 4:
                self._light_maps.clear()
            world = self._world_for(spec)
            z = self.drawer.depth(world.client, view.intrinsics, view.world_T_light, view.near_m, view.far_m)
            if composite:
                if self._static_light is None:
                    static = self.world_spec.build(layer="static")
                    self._static_light = self.drawer.depth(static.client, view.intrinsics, view.world_T_light,
                                                           view.near_m, view.far_m)
                    self.drawer.forget(static.client)
                    static.close()
                z = np.minimum(z, self._static_light)
            self._light_maps[key] = z
        return self._light_maps[key]

    def _shadow_grid(self, spec: CameraSpec, world_T_optical: np.ndarray) -> Optional[FixedShadowGrid]:
        """A fixed Kinect's background on the shadow test's grid (its frames are composited over
        that background), made once as the background is; None where the camera draws the whole
        scene. :func:`shade` uses it only at the pose it was made at."""
        if self._inline or spec.kind == "stereo":
            return None
        grid = self._shadow_grids.get(spec.name)
        if grid is None:
            bg_z = self._background(spec, world_T_optical)[1]
            assert self._light is not None
            grid = FixedShadowGrid.of(bg_z, bg_z < spec.far_m, spec.drawn, world_T_optical, self._light, _LIGHT_WORLD)
            self._shadow_grids[spec.name] = grid
        return grid

    def render(self, camera: str, world_T_optical: np.ndarray, snapshot: SceneSnapshot | None,
               capture_time: float, motion: tuple = (), camera_velocity: Optional[tuple] = None) -> Frame:
        """Render ``camera`` at its true pose ``world_T_optical`` (with the scene ``snapshot``
        applied, unless rendering inline) and return what its driver would publish. ``motion``:
        the bodies that move, as (body id, position m, velocity m/s) in the world;
        ``camera_velocity``: the camera's own (linear m/s, angular rad/s) in the world (None: at
        rest)."""
        started = time.perf_counter()
        spec = self.cameras[camera]
        bgr, z_m, seg = self._draw(spec, world_T_optical, snapshot)
        seen_bgr = bgr
        images = self.images[camera]
        if motion and images.moves_bodies:
            background = None if self._inline else self._background(spec, world_T_optical)[0]
            seen_bgr = images.move_bodies(bgr, seg, spec.drawn, world_T_optical, motion, background)
        glossy = None
        for body in self.glossy_ids:
            hit = (seg & 0xFFFFFF) == body
            glossy = hit if glossy is None else glossy | hit
        if glossy is not None:
            glossy &= seg >= 0
        light = np.asarray(world_T_optical, dtype=float)[:3, :3].T @ _LIGHT_WORLD
        lit = None
        if self._light is not None and "shadows" in spec.errors:
            seen_bgr, lit = shade(seen_bgr, z_m, z_m < spec.far_m, spec.drawn, world_T_optical, self._light,
                                  self._light_depth(spec, capture_time), _LIGHT_WORLD,
                                  self._shadow_grid(spec, world_T_optical))
        seen_bgr = images.add_highlight(seen_bgr, z_m, glossy, spec.drawn, light, lit)
        if spec.kind == "stereo":
            seen_bgr = images.blur_own_motion(seen_bgr, z_m, seg, spec.drawn, world_T_optical, motion,
                                              camera_velocity)
        rng = self.rngs[camera]
        colour = images.apply(seen_bgr, capture_time)
        if spec.kind == "kinect":
            # the depth's amplitude is the IR's: the colour image's light does not reach it
            frame = Frame(camera, capture_time, cm.add_color_noise(colour, spec.color_noise_sigma, rng),
                          depth_mm=self.models[camera].apply(z_m, bgr, glossy))
        else:
            # the matcher works on the images as exposed (shadows, highlight, blur)
            frame = Frame(camera, capture_time, cm.add_color_noise(colour, spec.color_noise_sigma, rng),
                          disparity=self.models[camera].apply(z_m, seen_bgr, glossy, spec.drawn, light))
        frame.render_s = time.perf_counter() - started
        return frame

    def close(self) -> None:
        self.drawer.close()
        if not self._inline:
            for world in self.worlds.values():
                world.close()
        self.worlds = {}


def worker_loop(conn: Connection) -> None:
    """A render worker: receives (world spec, cameras, seed), then render jobs, until None."""
    cv2.setNumThreads(1)  # one worker, one core: the workers run side by side
    world_spec, cameras, seed, which, slots_name, slot_bytes = conn.recv()
    # one worker per core: llvmpipe rasterises on this worker's thread alone
    renderer = CameraRenderer(world_spec, cameras, seed, renderer=which, gl_threads=1)
    slots = FrameSlots(slot_bytes, SLOTS, name=slots_name)
    conn.send(("ready", None))
    try:
        while True:
            message = conn.recv()
            if message is None:
                break
            ticket, camera, pose, snapshot, capture_time, motion, camera_velocity = message
            frame = renderer.render(camera, pose, snapshot, capture_time, motion, camera_velocity)
            arrays = {k: v for k, v in (("bgr", frame.bgr), ("depth_mm", frame.depth_mm),
                                        ("disparity", frame.disparity)) if v is not None}
            conn.send((ticket, slots.write(frame.camera, frame.capture_time, frame.render_s, arrays)))
    except (EOFError, OSError):  # the simulation has gone (or closed the socket while we sent)
        pass
    finally:
        renderer.close()
        slots.close()
        conn.close()


def frame_bytes(camera: CameraSpec) -> int:
    """The bytes of one frame of ``camera``: bgr8 and uint16 depth, or bgr8 and float32 disparity."""
    pixels = camera.intrinsics.width * camera.intrinsics.height
    return pixels * (3 + (2 if camera.kind == "kinect" else 4))


def _start_worker(world_spec: WorldSpec, cameras: list[CameraSpec], seed: int, renderer: str,
                  slots: FrameSlots) -> tuple[Connection, subprocess.Popen]:
    """Start a worker in a fresh interpreter, connected by a socket pair."""
    ours, theirs = socket.socketpair()
    proc = subprocess.Popen([sys.executable, "-m", "hybrid_vs.sim.render_worker", "--fd", str(theirs.fileno())],
                            pass_fds=[theirs.fileno()], stdout=subprocess.DEVNULL)
    theirs.close()
    conn = Connection(ours.detach())
    conn.send((world_spec, cameras, seed, renderer, slots.name, slots.slot_bytes))
    return conn, proc


class RenderPool:
    """Cameras rendered asynchronously: ``submit`` returns a ticket, ``result`` waits for it.

    With ``workers == 0`` everything renders inline, in the simulation's own world.
    ``renderer`` is one of :data:`RENDERERS`.
    """

    def __init__(self, world_spec: WorldSpec, cameras: list[CameraSpec], seed: int, workers: int,
                 inline_world: SimWorld | None = None, start_timeout_s: float = 60.0,
                 renderer: str = "gl") -> None:
        if renderer not in RENDERERS:
            raise ValueError(f"renderer: {renderer!r} is not one of {', '.join(RENDERERS)}")
        self.cameras = cameras
        self.workers = workers
        self._inline: CameraRenderer | None = None
        self._conns: list[Connection] = []
        self._slots: list[FrameSlots] = []
        self._procs: list[subprocess.Popen] = []
        self._assign: dict[str, int] = {}
        self._done: dict[int, Frame] = {}
        self._pending: dict[int, int] = {}
        self._next = 0
        if workers <= 0:
            self._inline = CameraRenderer(world_spec, cameras, seed, world=inline_world, renderer=renderer)
            return
        groups = _balance(cameras, workers)
        for w, group in enumerate(groups):
            slots = FrameSlots(max(frame_bytes(c) for c in group), SLOTS)
            self._slots.append(slots)
            conn, proc = _start_worker(world_spec, group, seed, renderer, slots)
            self._conns.append(conn)
            self._procs.append(proc)
            for c in group:
                self._assign[c.name] = w
        for w, conn in enumerate(self._conns):
            if not conn.poll(start_timeout_s):
                self.close()
                raise RuntimeError(f"render worker {w} did not start within {start_timeout_s} s")
            conn.recv()

    def submit(self, camera: str, world_T_optical: np.ndarray, snapshot: SceneSnapshot, capture_time: float,
               motion: tuple = (), camera_velocity: Optional[tuple] = None) -> int:
        """Start rendering ``camera``; returns a ticket for :meth:`result`. ``motion`` and
        ``camera_velocity``: see :meth:`CameraRenderer.render`."""
        ticket = self._next
        self._next += 1
        if self._inline is not None:
            self._done[ticket] = self._inline.render(camera, world_T_optical, None, capture_time, motion,
                                                     camera_velocity)
        else:
            w = self._assign[camera]
            self._conns[w].send((ticket, camera, world_T_optical, snapshot, capture_time, motion, camera_velocity))
            self._pending[ticket] = w
        return ticket

    def result(self, ticket: int, timeout_s: float = 30.0) -> Frame:
        """The frame of ``ticket``, waiting up to ``timeout_s`` (TimeoutError after)."""
        while ticket not in self._done:
            w = self._pending[ticket]
            if not self._conns[w].poll(timeout_s):
                raise TimeoutError(f"render worker {w} gave no frame within {timeout_s} s")
            got, header = self._conns[w].recv()
            self._pending.pop(got, None)
            self._done[got] = self._frame(w, header)
        return self._done.pop(ticket)

    def _frame(self, worker: int, header: FrameHeader) -> Frame:
        return Frame(header.camera, header.capture_time, render_s=header.render_s,
                     **self._slots[worker].read(header))

    def close(self) -> None:
        """Stop the workers (each by its own pipe; joined with a timeout). Our end of each socket
        is closed before the wait: a worker blocked sending a frame nobody will read then fails
        its send and ends at once."""
        if self._inline is not None:
            self._inline.close()
            self._inline = None
        for conn in self._conns:
            try:
                conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            conn.close()
        for proc in self._procs:
            try:
                proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                proc.terminate()
                proc.wait(timeout=2.0)
        for slots in self._slots:
            slots.close()
        self._conns, self._procs, self._slots = [], [], []


def _balance(cameras: list[CameraSpec], workers: int) -> list[list[CameraSpec]]:
    """Share the cameras among workers by their pixel rate (greedy, largest first)."""
    load = [0.0] * workers
    groups: list[list[CameraSpec]] = [[] for _ in range(workers)]
    weight = {c.name: c.intrinsics.width * c.intrinsics.height * (2.0 if c.kind == "stereo" else 1.0)
              for c in cameras}
    for c in sorted(cameras, key=lambda c: -weight[c.name]):
        w = int(np.argmin(load))
        groups[w].append(c)
        load[w] += weight[c.name]
    return [g for g in groups if g]

