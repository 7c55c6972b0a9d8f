"""What the Python tests send a live server: the example scene of examples/scene.json, and
synthetic highway frames for streams."""
import json
import os

import numpy as np

from server_fixtures import SOURCE_DIR


def example_scene():
    """The (9, 16, 2) tracks of examples/scene.json, in metres."""
    with open(os.path.join(SOURCE_DIR, "examples", "scene.json")) as f:
        return np.array(json.load(f)["tracks"], dtype=np.float64)


def highway(n_frames, lanes=3, per_lane=4):
    """Synthetic traffic: per_lane vehicles in each lane, 25 m apart, at 30 m/s, 10 Hz."""
    for k in range(n_frames):
        vehicles = [(lane * 100 + i + 1, lane, 3.7 * (lane - 0.5), 25.0 * i + 3.0 * k)
                    for lane in range(1, lanes + 1) for i in range(per_lane)]
        yield (k, k * 100_000, vehicles)
