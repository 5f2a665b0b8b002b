"""Collision visuals of a run: the closest pair and the links within the margin at each animation frame."""

from __future__ import annotations

import numpy as np

from ..model.collision import CollisionScene
from ..model.robot import Robot
from .run_view import RunView

__all__ = ["SafetyTrack"]


class SafetyTrack:
    """Closest pair and per-link violations at the animation frames (:mod:`robosculpt.analysis.collisions`).

    Attributes:
        patient: the patient model placed at the run's cavity.
        margin: the safety margin (m).
        distance: smallest distance (m) over every pair at each frame, (F,).
        pair: names of that pair at each frame.
        witness: its witness points (world, m), (F, 2, 3).
        violated: per frame and visual geometry, whether one of its pairs is within the margin, (F, G).
    """

    def __init__(self, robot: Robot, run: RunView, visual_names: list[str], frames: np.ndarray) -> None:
        self.patient = run.patient_model()
        scene = CollisionScene(robot, self.patient)
        n_pairs = len(scene.pairs)
        self.margin = scene.margin
        index = {name: i for i, name in enumerate(scene.names)}
        incidence = np.zeros((n_pairs, len(visual_names)), dtype=bool)
        for g, name in enumerate(visual_names):
            i = index.get(name)
            if i is None:
                continue
            for k, (a, b) in enumerate(scene.pairs):
                incidence[k, g] = a == i or b == i
        F = frames.shape[0]
        self.distance = np.empty(F)
        self.pair: list[tuple[str, str]] = []
        self.witness = np.empty((F, 2, 3))
        self.violated = np.zeros((F, len(visual_names)), dtype=bool)
        for f, k in enumerate(frames):
            d = scene.distances_unchecked(run.q[k])
            j = int(np.argmin(d))
            self.distance[f] = d[j]
            self.pair.append(scene.pair_names(j))
            self.witness[f] = scene.witness(j)
            self.violated[f] = (incidence & (d < self.margin)[:, None]).any(axis=0)
