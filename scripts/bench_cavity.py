"""Planning a mesh task (issue 14): the mastoid preset from its files to the sampled task, median of 5 runs.

Stages: load (the TOML, the meshes, the opening), the distance fields, slicing and paths (burr regions checked
on the exact meshes, what the tool reaches, rings, links), timing (smoothing, the time law), the axis search,
sampling (R_d, q7_d, clearances).
Goal: the whole plan under 5 s on this machine. Usage: python scripts/bench_cavity.py [PRESET_OR_FILE]
"""

from __future__ import annotations

import statistics
import sys
import time

from robosculpt.task import load_spec
from robosculpt.task.mesh.distance_field import cavity_fields
from robosculpt.task.mesh.exact import ExactClearance
from robosculpt.task.mesh.layers import plan_layers
from robosculpt.task.mesh.reach import reach_of
from robosculpt.task.mesh.spec import FIELD_MARGIN, FIELD_PITCH, LayerPlan


def plan_once(source: str) -> dict[str, float]:
    out: dict[str, float] = {}
    t0 = time.perf_counter()
    spec = load_spec(source)
    t1 = time.perf_counter()
    fields = cavity_fields(spec.cavity, pitch=FIELD_PITCH, margin=FIELD_MARGIN)
    t2 = time.perf_counter()
    exact, reach = ExactClearance(spec.cavity, fields), reach_of(spec.cavity, fields, spec.tool, spec.search)
    toolpath = plan_layers(spec.cavity, spec.tool, spec.pattern, spec.corner_radius / 3, exact, reach)
    t3 = time.perf_counter()
    plan = spec.layer_plan  # the same work once more through the spec, to hand on
    assert isinstance(plan, LayerPlan) and len(plan.toolpath.heights) == len(toolpath.heights) and fields.grid.shape
    t3b = time.perf_counter()
    _ = spec.timed
    t4 = time.perf_counter()
    _ = spec.axes
    t5 = time.perf_counter()
    task = spec.sample()
    t6 = time.perf_counter()
    out.update(
        load=t1 - t0, slicing_and_paths=t3 - t2, distance_fields=t2 - t1, timing=t4 - t3b, axis_search=t5 - t4, sampling=t6 - t5
    )
    out["total"] = (
        out["load"] + out["slicing_and_paths"] + out["distance_fields"] + out["timing"] + out["axis_search"] + out["sampling"]
    )
    out["samples"] = task.n
    return out


def main() -> None:
    source = sys.argv[1] if len(sys.argv) > 1 else "mastoid"
    plan_once(source)  # warm the imports
    runs = [plan_once(source) for _ in range(5)]
    print(f"{source}: {int(runs[0]['samples'])} samples; median of 5 plans (s)")
    for key in ("load", "slicing_and_paths", "distance_fields", "timing", "axis_search", "sampling", "total"):
        print(f"  {key:18s} {statistics.median(r[key] for r in runs):.3f}")
    print("goal: total <= 5 s")


if __name__ == "__main__":
    main()
