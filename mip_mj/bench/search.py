"""What a worst-case search costs beside a sweep of as many episodes (issue 27): the whole
processes ``python -m mip_mj.falsify robustness --budget N --workers W`` and ``python -m
mip_mj.sweep robustness -n N --workers W`` timed in turn, ``repeat`` pairs, so that both met
the same load; the ratio of their medians (each command's files written to a fresh folder)."""

from __future__ import annotations

import statistics
import sys
import tempfile

from mip_mj.bench.startup import wall_s

ROBUSTNESS = "robustness"


def search_vs_sweep(n: int = 192, workers: int = 2, repeat: int = 3) -> dict[str, float]:
    """Median whole-process wall times (s) of the search and the sweep, and their ratio."""
    falsify, sweep = [], []
    with tempfile.TemporaryDirectory(prefix="mip-bench-search-") as folder:
        for i in range(repeat):
            falsify.append(wall_s([sys.executable, "-m", "mip_mj.falsify", ROBUSTNESS, "--budget", str(n),
                                   "--workers", str(workers), "--out", f"{folder}/f{i}"], ok=(0, 1)))
            sweep.append(wall_s([sys.executable, "-m", "mip_mj.sweep", ROBUSTNESS, "-n", str(n),
                                 "--workers", str(workers), "--out", f"{folder}/s{i}"], ok=(0, 1)))
    f, s = statistics.median(falsify), statistics.median(sweep)
    return {"episodes": n, "workers": workers, "falsify_s": f, "sweep_s": s, "ratio": f / s,
            "ratios": [a / b for a, b in zip(falsify, sweep, strict=True)]}


def search_line(r: dict[str, float]) -> str:
    return (f"falsify robustness --budget {r['episodes']} --workers {r['workers']}: {r['falsify_s']:.2f} s against "
            f"sweep robustness -n {r['episodes']}: {r['sweep_s']:.2f} s, {r['ratio']:.3f}× (median of pairs in "
            f"turn; pairs {', '.join(f'{x:.3f}' for x in r['ratios'])})")
