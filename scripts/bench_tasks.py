"""Task generation time (median of 7 runs): Task 1 (48,001 samples) and Task 2 (60,001).

Usage: python scripts/bench_tasks.py
"""

from __future__ import annotations

from _bench import median_time

from robosculpt.task import load_spec


def main() -> None:
    for name in ("task1", "task2"):
        spec = load_spec(name)
        t = median_time(spec.sample, 1, 7)
        print(
            f"{name}: {spec.samples} samples, median {t * 1e3:.1f} ms per sampled task "
            f"({t / spec.samples * 1e9:.0f} ns per sample)"
        )


if __name__ == "__main__":
    main()
