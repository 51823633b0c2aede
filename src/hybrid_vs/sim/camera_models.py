"""Camera models for the simulated workcell, gathered: one module per piece.

* :mod:`hybrid_vs.perception.camera`: :class:`PinholeIntrinsics` (pybullet-free geometry);
* :mod:`hybrid_vs.sim.pybullet_camera`: TinyRenderer as a pinhole camera (:func:`render`);
* :mod:`hybrid_vs.sim.kinect_model`: :class:`KinectDepthModel` (:class:`KinectNoiseParams`);
* :mod:`hybrid_vs.sim.stereo_model`: :class:`StereoDisparityModel` (:class:`StereoParams`);
* :mod:`hybrid_vs.sim.sensor_noise`: the shared random draws and :func:`add_color_noise`.
"""
from __future__ import annotations

from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.sim.kinect_model import KinectDepthModel, KinectNoiseParams
from hybrid_vs.sim.pybullet_camera import depth_buffer_to_z, projection_matrix, render, view_matrix
from hybrid_vs.sim.sensor_noise import add_color_noise
from hybrid_vs.sim.stereo_model import StereoDisparityModel, StereoParams

__all__ = [
    "PinholeIntrinsics",
    "projection_matrix",
    "view_matrix",
    "depth_buffer_to_z",
    "render",
    "KinectNoiseParams",
    "KinectDepthModel",
    "StereoParams",
    "StereoDisparityModel",
    "add_color_noise",
]

