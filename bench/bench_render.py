"""Render plus sensor model per camera frame, both renderers side by side (not a test).

    python bench/bench_render.py [--sim-seconds S] [--json FILE]

A ball run of the simulator (no cameras) records, at each camera's rate, the scene and the
camera's true pose. Then each renderer (``gl`` and ``tinyrenderer``) renders every recorded frame
through hybrid_vs.sim.rendering.CameraRenderer as a render worker does (its own worlds, the
Kinects' static background drawn once, one thread): the drawing, the colour noise and the
Kinect depth or stereo disparity model. Medians in ms, per camera kind and renderer, and the
drawing alone (``draw``); the same frames in the ideal world (``_ideal``) and with every error
source but the shadows (``_no_shadows``). Each frame has its own instant, so each draws its own
shadow map. For the choice of renderer, Embree's ray casting (embreex) of the same
meshes is timed too: the intersections alone, before any shading or sensor model, for the
Kinects' moving layer and the stereo's whole scene.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from hybrid_vs.sim import scene_mesh
from hybrid_vs.sim.errors import with_world
from hybrid_vs.sim.rendering import RENDERERS, CameraRenderer
from hybrid_vs.sim.simulation import Simulation, camera_specs, pose_velocity

SEED = 7


def record(sim_seconds: float) -> tuple[Simulation, list]:
    """(the simulation, [(camera, world_T_optical, snapshot, sim time s, camera velocity)]) of a
    ball run, cameras at their rates; the stereo's velocity (linear m/s, angular rad/s, world)
    over the step before its frame."""
    sim = Simulation("ball", tcp_speed_limit=0.25, enable_cameras=False)
    specs = camera_specs(sim.sim_cfg)
    period = {s.name: 1.0 / float(sim.sim_cfg[s.kind]["rate"]) for s in specs}
    due = {s.name: 1.0 for s in specs}     # after the first simulated second
    shots = []
    stereo_was = sim.world.stereo_pose()
    while sim.time < sim_seconds:
        sim.step()
        stereo_now = sim.world.stereo_pose()
        for s in specs:
            if sim.time + 1e-9 >= due[s.name]:
                due[s.name] += period[s.name]
                stereo = s.kind == "stereo"
                pose = stereo_now if stereo else sim.world.kinect_pose(s.name)
                velocity = pose_velocity(stereo_was, stereo_now, sim.dt) if stereo else None
                shots.append((s.name, pose, sim.world.snapshot(), sim.time, velocity))
        stereo_was = stereo_now
    return sim, shots


def time_renderer(sim: Simulation, shots: list, renderer: str, world: str | None = None,
                  off: tuple[str, ...] = ()) -> dict:
    """Median ms per frame (sensor models included, and drawing alone) with ``renderer``, the
    sensors of ``world`` (default: the simulation's) with the sources ``off`` switched off."""
    specs = camera_specs(with_world(sim.sim_cfg, world, off))
    kinds = {s.name: s.kind for s in specs}
    cv2.setNumThreads(1)     # one worker, one core, as hybrid_vs.sim.rendering.worker_loop sets it
    r = CameraRenderer(sim.world_spec, specs, SEED, renderer=renderer, gl_threads=1)
    try:
        for s in specs:                      # warm-up: contexts, meshes, the Kinects' backgrounds
            first = next(shot for shot in shots if shot[0] == s.name)
            r.render(s.name, first[1], first[2], -1.0)
        full = {"kinect": [], "stereo": []}
        draw = {"kinect": [], "stereo": []}
        for camera, pose, snapshot, at, velocity in shots:
            spec = r.cameras[camera]
            started = time.perf_counter()
            r.render(camera, pose, snapshot, at, camera_velocity=velocity)
            full[kinds[camera]].append(time.perf_counter() - started)
            started = time.perf_counter()
            r._draw(spec, pose, snapshot)
            draw[kinds[camera]].append(time.perf_counter() - started)
    finally:
        r.close()
    out = {}
    for kind in ("kinect", "stereo"):
        out[f"render_{kind}_ms"] = round(1e3 * float(np.median(full[kind])), 2)
        out[f"render_{kind}_draw_ms"] = round(1e3 * float(np.median(draw[kind])), 2)
    return out


def time_embree(sim: Simulation, shots: list) -> dict:
    """Embree's intersections of every pixel's ray (rtcIntersect1 per ray, as embreex runs them)."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    from hybrid_vs.sim.world import SimWorld
    specs = {s.name: s for s in camera_specs(sim.sim_cfg)}
    worlds = {"kinect": sim.world_spec.build(layer="dynamic"), "stereo": sim.world_spec.build()}
    shapes = {k: scene_mesh.scene_shapes(w.client) for k, w in worlds.items()}
    times = {"kinect": [], "stereo": []}
    try:
        for camera, pose, snapshot, _at, _velocity in shots[: 60]:
            kind = specs[camera].kind
            world: SimWorld = worlds[kind]
            world.apply_snapshot(snapshot)
            started = time.perf_counter()
            frames = scene_mesh.link_frames(world.client, shapes[kind])
            tris = np.concatenate([(s.vertices[s.triangles] @ f[:3, :3].T + f[:3, 3])
                                   for s, f in zip(shapes[kind], frames)]).astype(np.float32)
            scene = rtcore_scene.EmbreeScene()
            TriangleMesh(scene, tris)
            intr = specs[camera].intrinsics
            rx, ry = intr.ray_grid()
            rays = np.stack([rx, ry, np.ones_like(rx)], axis=-1).reshape(-1, 3) @ pose[:3, :3].T
            origins = np.broadcast_to(pose[:3, 3], rays.shape).astype(np.float32)
            scene.run(np.ascontiguousarray(origins), np.ascontiguousarray(rays, dtype=np.float32), output=1)
            times[kind].append(time.perf_counter() - started)
    finally:
        for w in worlds.values():
            w.close()
    return {f"raycast_{k}_ms_embree": round(1e3 * float(np.median(v)), 2) for k, v in times.items() if v}


def render_figures(sim_seconds: float = 6.0) -> dict:
    sim, shots = record(sim_seconds)
    try:
        figures: dict = {"render_frames": len(shots)}
        for renderer in RENDERERS:
            for key, value in time_renderer(sim, shots, renderer).items():
                figures[key if renderer == "gl" else key.replace("_ms", "_ms_tinyrenderer")] = value
        # the same frames with the ideal world's sensor models (none of the real cell's error sources)
        for key, value in time_renderer(sim, shots, "gl", "ideal").items():
            figures[key.replace("_ms", "_ms_ideal")] = value
        # and every source but the shadows, the dearest of them
        for key, value in time_renderer(sim, shots, "gl", None, ("shadows",)).items():
            figures[key.replace("_ms", "_ms_no_shadows")] = value
        figures.update(time_embree(sim, shots))
    finally:
        sim.close()
    for kind in ("kinect", "stereo"):
        figures[f"render_{kind}_ms_median"] = figures.pop(f"render_{kind}_ms")
        figures[f"render_{kind}_speedup"] = round(figures[f"render_{kind}_ms_tinyrenderer"]
                                                  / figures[f"render_{kind}_ms_median"], 2)
    return figures


def emit(figures: dict, path: str | None) -> None:
    """Print ``figures`` as JSON (sorted keys) and, with ``path``, write them there too."""
    text = json.dumps(figures, indent=2, sort_keys=True)
    print(text)
    if path:
        Path(path).write_text(text + "\n", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=6.0)
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args(argv)
    emit(render_figures(args.sim_seconds), args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
