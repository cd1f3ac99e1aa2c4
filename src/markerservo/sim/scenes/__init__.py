"""Built-in scenes (the YAML files beside this module) and the scene loader."""

from markerservo.sim.scene import SCENES_DIR, list_scenes, load_scene, resolve_scene, validate

__all__ = ["SCENES_DIR", "list_scenes", "load_scene", "resolve_scene", "validate"]
