"""The embedded simulator: scenes, robots, cameras, and images rendered from them.

>>> world = World.from_scene("chase", seed=0)               # doctest: +SKIP
>>> obs = world.step(Command(0.1, 0.0, 0.2))                  # doctest: +SKIP
>>> obs.images["front"], obs.odometry, world.truth().robots   # doctest: +SKIP
"""

from markerservo.sim.render import (
    Effects,
    MarkerDecal,
    Polygon,
    SceneGeometry,
    Solid,
    TextureDecal,
    apply_effects,
    box_solid,
    marker_corners,
    render_clean,
    render_marker,
    render_planar,
    render_view,
)
from markerservo.sim.robots import ROBOT_MODELS, RobotModel, robot_model
from markerservo.sim.scene import (
    BoxSpec,
    CameraSpec,
    FloorSpec,
    MarkerMotion,
    MarkerSpec,
    RobotSpec,
    Scene,
    WallSpec,
    flat_pose,
    list_scenes,
    load_scene,
    look_at,
    upright_pose,
    validate,
)
from markerservo.sim.world import (
    RobotState,
    SimCamera,
    SimObservation,
    SimRobot,
    Truth,
    VisibleMarker,
    World,
)

__all__ = [
    "ROBOT_MODELS",
    "BoxSpec",
    "CameraSpec",
    "Effects",
    "FloorSpec",
    "MarkerDecal",
    "MarkerMotion",
    "MarkerSpec",
    "Polygon",
    "RobotModel",
    "RobotSpec",
    "RobotState",
    "Scene",
    "SceneGeometry",
    "SimCamera",
    "SimObservation",
    "SimRobot",
    "Solid",
    "TextureDecal",
    "Truth",
    "VisibleMarker",
    "WallSpec",
    "World",
    "apply_effects",
    "box_solid",
    "flat_pose",
    "list_scenes",
    "load_scene",
    "look_at",
    "marker_corners",
    "render_clean",
    "render_marker",
    "render_planar",
    "render_view",
    "robot_model",
    "upright_pose",
    "validate",
]
