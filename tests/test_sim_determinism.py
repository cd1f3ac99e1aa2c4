"""Issue 3: the same scene and seed give byte-identical frames and trajectories."""

from __future__ import annotations

import numpy as np

from markerservo.messages import Command
from markerservo.sim.world import World

NOISY = {
    "robots": {"tb3": {"noise": {"slip": 0.05, "odom_drift": 0.02}}},
    "cameras": {"front": {"effects": {"noise_sigma": 3.0, "exposure": 0.01, "jpeg_quality": 85}}},
}


def trace(seed: int) -> tuple[list[bytes], list[tuple[float, ...]]]:
    world = World.from_scene("chase_moving", seed=seed, overrides=NOISY)
    frames, poses = [], []
    for k in range(45):
        obs = world.step(Command(0.15, 0.0, 0.8 * np.sin(k / 7.0)))
        frames.extend(img.tobytes() for img in obs.images.values())
        r = world.truth().robots["tb3"]
        o = obs.odometry
        poses.append((r.x, r.y, r.theta, o.x, o.y, o.theta))
    return frames, poses


def test_same_seed_same_bytes_and_path_other_seed_differs() -> None:
    frames_a, poses_a = trace(11)
    frames_b, poses_b = trace(11)
    assert len(frames_a) == 45
    assert frames_a == frames_b
    assert poses_a == poses_b
    frames_c, poses_c = trace(12)
    assert frames_a != frames_c  # noise and slip come from the seed
    assert poses_a != poses_c
