"""The time of the route classes in space (``routes3d.classes_at_t_3d``, what ``find_routes`` runs)
on scattered boxes: 400, 3,000 and 20,000 boxes 0.1-0.4 across in [1, 9] x [-5, 5]^2, ends at
(0, 0, 0) and (10, 0, 0), t = 0.05, seed 0; prints one line per scene (time, class lengths).
Run: ``.venv/bin/python benchmarks/routes3d_scale.py`` (not part of ``make bench``)."""

from __future__ import annotations

import time

import numpy as np

from splinesynth.pipeline.routes3d import SolidScene, classes_at_t_3d


def scattered_boxes(count: int, seed: int = 1) -> list[np.ndarray]:
    """The corners (8, 3) of ``count`` random boxes, the ones within 0.3 of an end left out."""
    rng = np.random.default_rng(seed)
    lo = rng.uniform([1, -5, -5], [9, 5, 5], size=(count, 3))
    hi = lo + rng.uniform(0.1, 0.4, size=(count, 3))
    ends = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    gap = np.linalg.norm(np.maximum(np.maximum(lo[:, None] - ends, ends - hi[:, None]), 0.0), axis=2).min(axis=1)
    return [
        np.array([[x, y, z] for x in (a[0], b[0]) for y in (a[1], b[1]) for z in (a[2], b[2])])
        for a, b in zip(lo[gap > 0.3], hi[gap > 0.3])
    ]


def main() -> None:
    for count in (400, 3000, 20000):
        scene = SolidScene.build(scattered_boxes(count))
        start = time.perf_counter()
        classes = classes_at_t_3d(scene, (0, 0, 0), (10, 0, 0), 0.05, 1.25, seed=0)
        seconds = time.perf_counter() - start
        print(f"{count:6d} boxes: {seconds:.2f} s, classes {[round(c.length, 3) for c in classes]}")


if __name__ == "__main__":
    main()
