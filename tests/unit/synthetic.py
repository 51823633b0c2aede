"""Synthetic depth images for the perception tests: exact depths of simple shapes seen by a
pinhole camera."""
import numpy as np


def pixel_grid(intr):
    """(u, v) pixel coordinates of every pixel of an image of ``intr``'s size."""
    v, u = np.mgrid[0:intr.height, 0:intr.width].astype(np.float64)
    return u, v


def sphere_depth_m(intr, centre, radius):
    """Front-surface depth z (m) of a sphere through every pixel (NaN where the ray misses)."""
    u, v = pixel_grid(intr)
    d = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)
    c = np.asarray(centre, float)
    a = (d * d).sum(-1)
    b = (d * c).sum(-1)
    disc = b * b - a * (c @ c - radius * radius)
    with np.errstate(invalid="ignore"):
        return np.where(disc > 0, (b - np.sqrt(disc)) / a, np.nan)


def disk_depth_m(intr, centre, normal, radius, inner_radius=0.0):
    """Depth z (m) of a flat disk (an annulus from ``inner_radius``) of ``radius`` about ``centre``
    with unit ``normal``, through every pixel (NaN where the ray misses it)."""
    u, v = pixel_grid(intr)
    d = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)
    c = np.asarray(centre, float)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (n @ c) / (d @ n)
    r = np.linalg.norm(d * t[..., None] - c, axis=-1)
    return np.where((t > 0) & (r <= radius) & (r >= inner_radius), t, np.nan)
