"""``python -m mip_mj.sweep SCENARIO.yaml``: a robustness sweep over parameter draws.

Every episode is the same pure function as ``mip_mj.run`` (scenario, parameter set, seed);
episode i's seed is spawned from the master seed (``SeedSequence(master).spawn(n)[i]``), so
results do not depend on the number of workers or the order they finish in. With the
``uniform`` method an episode is exactly ``python -m mip_mj.run SCENARIO --seed <its seed>``
with the sweep's ±fraction randomization.

Writes in ``--out``: ``results.csv`` (one row per episode), ``summary.json``, PNG figures,
``worst/`` (MCAP + .rrd of the worst episodes), and ``episodes.jsonl`` (progress, for
``--resume``). Exit code 0 when the thresholds hold, 1 when not, 2 for bad input, 130 when
interrupted (finished episodes are kept).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import qmc

from mip_mj import scenario as scenario_mod
from mip_mj.episode import episode_params, simulate
from mip_mj.logged_episode import run_logged
from mip_mj.metrics import response_metrics
from mip_mj.outcome import evaluate
from mip_mj.output import write_atomic
from mip_mj.params import TABLE1, MipParams
from mip_mj.scenario import Randomize, Scenario, ScenarioError, Sweep

METRIC_KEYS = tuple(response_metrics(np.array([0.0, 1.0]), np.zeros(2), np.zeros(2), np.zeros((2, 2)), 0.0, 0.0))
COLUMNS = ("index", "seed", *TABLE1, "success", "status", "reason", *METRIC_KEYS)


# --- the design: which parameter set and seed each episode gets ------------------------
def episode_seeds(master: int, n: int) -> list[int]:
    """Episode i's seed, spawned from the master seed (independent of n's split)."""
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(master).spawn(n)]


def design(sweep: Sweep, master: int, n: int) -> list[dict[str, float] | None]:
    """Per episode: the factors (×nominal) of the varied parameters, or None for
    ``uniform``, whose draw is the episode's own seeded randomization."""
    k, f = len(sweep.names), sweep.fraction
    if sweep.method == "uniform":
        return [None] * n
    if sweep.method == "corners":
        corners = list(itertools.product((-1.0, 1.0), repeat=k))
        if n < len(corners):  # a seeded subset, in corner order
            pick = np.random.default_rng(master).choice(len(corners), size=n, replace=False)
            corners = [corners[i] for i in sorted(pick)]
        rows = [corners[i % len(corners)] for i in range(n)]  # n > 2^k repeats them, with new seeds
    else:  # Latin hypercube on [-1, 1]^k
        rows = (2 * qmc.LatinHypercube(d=k, seed=master).random(n) - 1).tolist()
    return [{name: 1.0 + f * v for name, v in zip(sweep.names, row, strict=True)} for row in rows]


def episode_scenario(sc: Scenario, sweep: Sweep, seed: int,
                     factors: dict[str, float] | None) -> tuple[Scenario, MipParams]:
    """One sweep episode: its scenario and the parameter set it runs on. ``uniform``: the
    sweep's seeded ±fraction draw (as ``mip_mj.run --seed``); a design: its factors times the
    scenario's own parameters. The controller is always designed on the scenario's nominal."""
    rnd = Randomize(fraction=sweep.fraction, names=sweep.names) if factors is None else None
    ep = sc.model_copy(update={"robot": sc.robot.model_copy(update={"randomize": rnd}), "seed": seed})
    params = episode_params(ep, seed) if factors is None else ep.base_params().scaled(factors)
    return ep, params


def run_episode(sc: Scenario, index: int, seed: int, factors: dict[str, float] | None) -> dict[str, Any]:
    """One sweep episode → its results row. Never raises: an exception is a failure row."""
    t0 = time.perf_counter()
    sweep = sc.sweep or Sweep()
    row: dict[str, Any] = {"index": index, "seed": seed}
    ep, params = episode_scenario(sc, sweep, seed, factors)
    row.update({k: getattr(params, k) for k in TABLE1})
    try:
        traj = simulate(ep, params, seed=seed)
        out = evaluate(ep, traj)
        row.update(success=out.success, status=traj.status, reason="; ".join(out.failures))
        row.update(out.metrics)
    except Exception as e:  # a crashing episode is a recorded failure, and the sweep goes on
        row.update(success=False, status="error", reason=f"{type(e).__name__}: {e}")
    row["wall_s"] = time.perf_counter() - t0
    return row


# --- executors ---------------------------------------------------------------------------
Task = tuple[int, int, dict[str, float] | None]


def run_local(sc: Scenario, tasks: list[Task], workers: int) -> Iterator[dict[str, Any]]:
    if workers <= 1:
        for task in tasks:
            yield run_episode(sc, *task)
        return
    # Workers ignore Ctrl-C: the parent catches it, keeps what finished and stops the rest.
    pool = ProcessPoolExecutor(max_workers=workers, initializer=signal.signal,
                               initargs=(signal.SIGINT, signal.SIG_IGN))
    pending: set[Future] = {pool.submit(run_episode, sc, *t) for t in tasks}
    try:
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        pool.shutdown(wait=not pending, cancel_futures=True)


def run_ray(sc: Scenario, tasks: list[Task], address: str | None) -> Iterator[dict[str, Any]]:
    try:
        import ray
    except ImportError:
        raise ScenarioError("--executor ray needs Ray: pip install -e '.[ray]'") from None
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(run_episode)
    sc_ref = ray.put(sc)
    pending = [remote.remote(sc_ref, *t) for t in tasks]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        for ref in pending:
            ray.cancel(ref)


# --- results -----------------------------------------------------------------------------
def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    def w(p: Path) -> None:
        with open(p, "w", newline="") as f:
            wr = csv.writer(f)
            wr.writerow(COLUMNS)
            for r in rows:
                wr.writerow([_csv_value(r.get(c)) for c in COLUMNS])

    write_atomic(path, w) if not path.exists() else _replace(path, w)


def _replace(path: Path, write: Callable[[Path], None]) -> None:
    """Rewrite one of the sweep's own files (results.csv, summary.json) atomically."""
    tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def percentile(values: list[float | None], q: float) -> float | None:
    """q-th percentile, an unsettled (None) value counting as +inf; None if empty."""
    if not values:
        return None
    v = np.array([math.inf if x is None else x for x in values], dtype=float)
    p = float(np.percentile(v, q, method="higher"))
    return p if math.isfinite(p) else math.inf


def settle(row: dict[str, Any]) -> float | None:
    """An episode's settling time: the later of position and pendulum (None: never)."""
    a, b = row.get("position_settling_time"), row.get("phi_settling_time")
    if a is None or b is None:
        return None
    return max(a, b)


def summarize(rows: list[dict[str, Any]], sweep: Sweep, n: int) -> dict[str, Any]:
    ok = [r for r in rows if r["success"]]
    rate = len(ok) / len(rows) if rows else 0.0
    phi = [r.get("max_abs_phi_deg") for r in rows]
    ts = [settle(r) for r in rows]
    p95_phi, p95_ts = percentile(phi, 95), percentile(ts, 95)
    checks = {"success_rate": (rate, sweep.min_success_rate, rate >= sweep.min_success_rate)}
    if sweep.max_p95_abs_phi_deg is not None:
        checks["p95_abs_phi_deg"] = (p95_phi, sweep.max_p95_abs_phi_deg,
                                     p95_phi is not None and p95_phi <= sweep.max_p95_abs_phi_deg)
    if sweep.max_p95_settling_time is not None:
        checks["p95_settling_time"] = (p95_ts, sweep.max_p95_settling_time,
                                       p95_ts is not None and p95_ts <= sweep.max_p95_settling_time)
    wall = [r["wall_s"] for r in rows if "wall_s" in r]
    return {
        "episodes": len(rows), "planned": n, "complete": len(rows) == n,
        "success_rate": rate,
        "thresholds": {k: {"value": v, "limit": lim, "pass": p} for k, (v, lim, p) in checks.items()},
        "pass": all(p for _, _, p in checks.values()) and len(rows) == n,
        "p50_abs_phi_deg": percentile(phi, 50), "p95_abs_phi_deg": p95_phi, "max_abs_phi_deg": percentile(phi, 100),
        "p50_settling_time": percentile(ts, 50), "p95_settling_time": p95_ts,
        "worst": [{k: r.get(k) for k in ("index", "seed", *TABLE1, "success", "reason", "max_abs_phi_deg")}
                  for r in worst(rows, sweep.keep_worst)],
        "mean_episode_wall_s": float(np.mean(wall)) if wall else None,
    }


def worst(rows: list[dict[str, Any]], k: int) -> list[dict[str, Any]]:
    """Failures first, then the largest pendulum deviation, then the longest settling."""
    def key(r: dict[str, Any]) -> tuple:
        ts = settle(r)
        return (r["success"], -(r.get("max_abs_phi_deg") or math.inf), -(math.inf if ts is None else ts))

    return sorted(rows, key=key)[:k]


def figures(rows: list[dict[str, Any]], sweep: Sweep, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    ts = [settle(r) for r in rows if settle(r) is not None]
    axes[0].hist(ts, bins=20, color="tab:blue")
    axes[0].set(xlabel="settling time (later of position, pendulum) [s]", ylabel="episodes",
                title=f"{len(rows) - len(ts)} never settled")
    phis = [r["max_abs_phi_deg"] for r in rows if r.get("max_abs_phi_deg") is not None]
    axes[1].hist(phis, bins=20, color="tab:orange")
    axes[1].set(xlabel="max |φ| [deg]", ylabel="episodes")
    fig.tight_layout()
    paths.append(out / "histograms.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    names = [n for n in sweep.names if any(r.get(n) is not None for r in rows)]
    cols = 4
    fig, axes = plt.subplots(math.ceil(len(names) / cols), cols, figsize=(12, 2.6 * math.ceil(len(names) / cols)),
                             squeeze=False)
    ok = np.array([bool(r["success"]) for r in rows])
    phi = np.array([np.nan if r.get("max_abs_phi_deg") is None else r["max_abs_phi_deg"] for r in rows])
    for ax, name in zip(axes.flat, names, strict=False):
        v = np.array([np.nan if r.get(name) is None else r[name] for r in rows])
        ax.scatter(v[ok], phi[ok], s=8, c="tab:green", label="success")
        ax.scatter(v[~ok], phi[~ok], s=12, c="tab:red", marker="x", label="failure")
        ax.set(xlabel=name, ylabel="max |φ| [deg]")
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    paths.append(out / "success_over_parameters.png")
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths


# --- the command -------------------------------------------------------------------------
class Progress:
    """A progress bar on a terminal (tqdm), nothing otherwise."""

    def __init__(self, total: int, initial: int) -> None:
        self.bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="ep", file=sys.stderr)

    def update(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def parse_args(argv: list[str] | None, prog: str) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog=prog, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", nargs="?", help="scenario YAML file, or a shipped scenario's name (--list)")
    p.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    p.add_argument("-n", type=int, help="episodes (default: the scenario's sweep.episodes)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local worker processes")
    p.add_argument("--executor", choices=("local", "ray"), default="local")
    p.add_argument("--ray-address", help="an existing Ray cluster (default: a local Ray runtime)")
    p.add_argument("--seed", type=int, help="master seed (default: the scenario's seed)")
    p.add_argument("--out", help="output folder (default: sweeps/<scenario>_<master seed>)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--json", action="store_true", help="print summary.json to stdout")
    p.add_argument("--resume", action="store_true", help="continue a sweep in --out")
    args = p.parse_args(argv)
    if not args.list and args.scenario is None:
        p.error("the scenario is required (a YAML file or a shipped name; --list shows them)")
    return args


def main(argv: list[str] | None = None, prog: str = "python -m mip_mj.sweep") -> int:
    args = parse_args(argv, prog)
    if args.list:
        print(scenario_mod.describe_shipped())
        return 0
    try:
        sc = scenario_mod.load(args.scenario, args.set)
        sweep = sc.sweep or Sweep()
        master = sc.seed if args.seed is None else args.seed
        n = sweep.episodes if args.n is None else args.n
        if n < 1 or master < 0 or args.workers < 1:
            raise ScenarioError("-n and --workers must be >= 1 and --seed >= 0")
        out = Path(args.out or Path("sweeps") / f"{sc.name}_{master}")
        config = {"scenario": sc.model_dump(mode="json"), "master_seed": master, "episodes": n}
        done = prepare_out(out, config, args.resume)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    seeds, factors = episode_seeds(master, n), design(sweep, master, n)
    tasks = [(i, seeds[i], factors[i]) for i in range(n) if i not in done]
    rows = list(done.values())
    progress = Progress(n, len(done))
    started = time.perf_counter()
    interrupted = False
    try:
        source = (run_ray(sc, tasks, args.ray_address) if args.executor == "ray"
                  else run_local(sc, tasks, args.workers))
        with open(out / "episodes.jsonl", "a") as log:
            for row in source:
                rows.append(row)
                log.write(json.dumps(row) + "\n")
                log.flush()
                progress.update()
    except KeyboardInterrupt:
        interrupted = True
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    finally:
        progress.close()
    elapsed = time.perf_counter() - started
    rows.sort(key=lambda r: r["index"])
    write_csv(out / "results.csv", rows)
    summary = summarize(rows, sweep, n)
    summary.update(master_seed=master, method=sweep.method, fraction=sweep.fraction, names=list(sweep.names),
                   executor=args.executor, workers=args.workers, wall_s=elapsed,
                   simulated_s_per_episode=sc.sim.duration, interrupted=interrupted)
    if not interrupted and rows:
        summary["figures"] = [str(p) for p in figures(rows, sweep, out)]
        summary["worst_logs"] = log_worst(sc, rows, sweep, master, n, out / "worst")
    _replace(out / "summary.json", lambda p: p.write_text(json.dumps(summary, indent=2) + "\n"))
    print(json.dumps(summary, indent=2) if args.json else summary_text(summary, out))
    if interrupted:
        print(f"interrupted: {len(rows)}/{n} episodes kept in {out}; continue with --resume", file=sys.stderr)
        return 130
    return 0 if summary["pass"] else 1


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


def log_worst(sc: Scenario, rows: list[dict[str, Any]], sweep: Sweep, master: int, n: int,
              folder: Path) -> list[str]:
    """Re-run the worst episodes with MCAP and Rerun logging (deterministic: same rows)."""
    files: list[str] = []
    factors = design(sweep, master, n)
    for r in worst(rows, sweep.keep_worst):
        if r["status"] == "error":
            continue
        i = r["index"]
        ep, params = episode_scenario(sc, sweep, r["seed"], factors[i])
        ep = ep.model_copy(update={"name": f"{sc.name}_episode{i}"})
        _, _, record = run_logged(ep, folder, mcap=True, rerun=True, params=params)
        files += [f for f in record["files"] if f.endswith((".mcap", ".rrd"))]
    return files


def summary_text(s: dict[str, Any], out: Path) -> str:
    def f(v: Any) -> str:
        return "—" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))

    lines = [f"sweep      {s['episodes']}/{s['planned']} episodes, {s['method']} ±{100 * s['fraction']:.0f} % "
             f"on {', '.join(s['names'])}; master seed {s['master_seed']}",
             f"verdict    {'PASS' if s['pass'] else 'FAIL'}",
             f"  {'':28s} {'value':>10s} {'limit':>10s}"]
    for k, t in s["thresholds"].items():
        lines.append(f"  {k:28s} {f(t['value']):>10s} {f(t['limit']):>10s}  {'ok' if t['pass'] else 'FAIL'}")
    lines += [f"  max |φ| p50 / p95 / max     {f(s['p50_abs_phi_deg'])} / {f(s['p95_abs_phi_deg'])} / "
              f"{f(s['max_abs_phi_deg'])} deg",
              f"  settling time p50 / p95     {f(s['p50_settling_time'])} / {f(s['p95_settling_time'])} s",
              f"  cost                        {f(s['mean_episode_wall_s'])} s per episode for "
              f"{s['simulated_s_per_episode']:.1f} s simulated; {s['wall_s']:.1f} s wall with "
              f"{s['workers'] if s['executor'] == 'local' else 'ray'} worker(s)",
              "worst episodes:"]
    for w in s["worst"]:
        p = "  ".join(f"{k}={w[k]:.4g}" for k in TABLE1 if w.get(k) is not None)
        lines.append(f"  #{w['index']} seed {w['seed']} {'ok' if w['success'] else 'FAIL'} "
                     f"max|φ|={f(w['max_abs_phi_deg'])}°  {p}  {w['reason']}")
    extra = ", figures, worst/" if s.get("figures") else ""
    lines.append(f"wrote      {out}/results.csv, summary.json{extra}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
