"""A sweep's files in its output folder, and resuming from them.

``sweep.json``: the sweep's configuration (scenario, master seed, episodes), written once;
``episodes.jsonl``: the journal, one finished row per line, appended and flushed as episodes
finish (what ``--resume`` reads back); ``results.csv``: one row per episode in index order
(floats as ``repr``, so they read back exactly); ``summary.json``. The files the sweep rewrites
are replaced atomically.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from mip_mj.metrics import response_metrics
from mip_mj.output import write_atomic
from mip_mj.params import TABLE1
from mip_mj.scenario import ScenarioError

METRIC_KEYS = tuple(response_metrics(np.array([0.0, 1.0]), np.zeros(2), np.zeros(2), np.zeros((2, 2)), 0.0, 0.0))
#: ``margin``: the episode's robustness margin (:mod:`mip_mj.outcome`), after its verdict.
COLUMNS = ("index", "seed", *TABLE1, "success", "status", "reason", "margin", *METRIC_KEYS)


def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    """``results.csv``: the header (``COLUMNS``), then one line per row in the given order."""
    def w(p: Path) -> None:
        with open(p, "w", newline="") as f:
            wr = csv.writer(f)
            wr.writerow(COLUMNS)
            for r in rows:
                wr.writerow([_csv_value(r.get(c)) for c in COLUMNS])

    write_atomic(path, w) if not path.exists() else replace_atomic(path, w)


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    """``summary.json`` (replacing the one of an earlier, interrupted run)."""
    replace_atomic(path, lambda p: p.write_text(json.dumps(summary, indent=2) + "\n"))


def replace_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Rewrite one of the sweep's own files (results.csv, summary.json) atomically."""
    tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def journaled(out: Path, rows: Iterable[dict[str, Any]]) -> Iterator[dict[str, Any]]:
    """Pass the rows through, appending each to ``out/episodes.jsonl`` (flushed: a kill loses
    at most the line it cuts, which ``prepare_out`` skips)."""
    with open(out / "episodes.jsonl", "a") as log:
        for row in rows:
            log.write(json.dumps(row) + "\n")
            log.flush()
            yield row


def prepare_out(out: Path, config: dict[str, Any], resume: bool) -> dict[int, dict[str, Any]]:
    """Create the output folder, or check it belongs to this sweep when resuming; returns the
    episodes already finished there."""
    cfg = out / "sweep.json"
    if cfg.exists() or (out / "results.csv").exists():
        if not resume:
            raise ScenarioError(f"{out} already holds a sweep; use --resume to continue it or another --out")
        if json.loads(cfg.read_text()) != json.loads(json.dumps(config)):
            raise ScenarioError(f"{out}/sweep.json: a different sweep (scenario, seed or -n); not resuming")
        done = {}
        progress = out / "episodes.jsonl"
        if progress.exists():
            for line in progress.read_text().splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:  # a line cut by a kill
                    continue
                done[row["index"]] = row
        return done
    if resume:
        raise ScenarioError(f"{out}: nothing to resume")
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(cfg, lambda p: p.write_text(json.dumps(config, indent=2) + "\n"))
    return {}
