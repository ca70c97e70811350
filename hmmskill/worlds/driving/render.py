"""The driver's perspective view of the road ahead (paper 000, Figure 5).

The physics model holds no road: the road is drawn only into the rendered scene, as
flat tiles, edge lines and centre dashes for the stretch around the car, added by a
scene callback. Simulation therefore pays nothing for it.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from dm_control.mujoco import engine, wrapper

from hmmskill.worlds.driving.car import CarPhysics
from hmmskill.worlds.driving.road import Road

ASPHALT = (0.25, 0.25, 0.27, 1.0)
PAINT = (0.95, 0.95, 0.9, 1.0)
EDGE_WIDTH = 0.15
DASH_WIDTH = 0.12
CAR_GROUP = 2  # the geom group of the car body in `car.car_xml`


def _add_box(scene, pos, half_size, yaw, rgba):
    if scene.ngeom >= scene.maxgeom:
        return
    c, s = math.cos(yaw), math.sin(yaw)
    mat = np.array([c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0])
    # Count the geom first: dm_control's scene wrapper exposes only geoms in use.
    scene.ngeom += 1
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom - 1], mujoco.mjtGeom.mjGEOM_BOX,
                        np.asarray(half_size, float), np.asarray(pos, float), mat,
                        np.asarray(rgba, np.float32))


def road_scene_callback(road: Road, s_from: float, s_to: float, ds: float = 2.0):
    """A dm_control scene callback drawing the road between arc lengths s_from and s_to."""
    s = np.arange(s_from, s_to, ds) + 0.5 * ds
    x, y, h = road.point(s)
    half = 0.5 * road.lane_width
    nx, ny = -np.sin(h), np.cos(h)
    tile = 0.5 * ds + 0.05  # a little overlap hides seams in curves

    def callback(physics, scene):
        for i in range(s.size):
            _add_box(scene, (x[i], y[i], 0.005), (tile, half, 0.005), h[i], ASPHALT)
            for side in (-1.0, 1.0):
                off = side * (half - EDGE_WIDTH)
                _add_box(scene, (x[i] + off * nx[i], y[i] + off * ny[i], 0.012),
                         (tile, 0.5 * EDGE_WIDTH, 0.002), h[i], PAINT)
            if i % 3 == 0:
                _add_box(scene, (x[i], y[i], 0.012), (0.5 * ds, 0.5 * DASH_WIDTH, 0.002),
                         h[i], PAINT)
    return callback


def render_driver_view(physics: CarPhysics, road: Road, height: int = 120, width: int = 160,
                       camera: str = "driver", ahead: float = 150.0, behind: float = 20.0,
                       s: float | None = None) -> np.ndarray:
    """An (height, width, 3) uint8 image from one of the car's cameras ("driver", "chase").

    The road is drawn from `behind` m behind to `ahead` m ahead of the car's arc
    length `s` (found by projecting the car when not given). The driver's camera
    sits inside the cabin, so its view leaves out the car's own geoms.
    """
    if s is None:
        x, y, _ = physics.pose()
        s, _ = road.project(x, y)
    callback = road_scene_callback(road, s - behind, s + ahead)
    n_tiles = int((ahead + behind) / 2.0) + 1
    cam = engine.Camera(physics, height=height, width=width, camera_id=camera,
                        max_geom=physics.model.ngeom + 4 * n_tiles + 50,
                        scene_callback=callback)
    option = wrapper.MjvOption()
    if camera == "driver":
        option.geomgroup[CAR_GROUP] = 0
    try:
        return cam.render(scene_option=option)
    finally:
        cam.scene.free()
