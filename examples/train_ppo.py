"""Train a PPO policy on the randomized robot, save it, and sweep it beside H₂-SMC.

    pip install -e '.[rl]'
    python examples/train_ppo.py [--scenario robustness] [--control-period 0.01]
                                 [--timesteps 1000000] [--max-minutes 12] [--episodes 64] [--seed 0] [--out runs/ppo]

Trains on ``MipMj-v0`` with the scenario's own randomization (robustness: ±25 % on every
Table 1 parameter, a fresh draw each episode) and disturbance, at ``--control-period``
(the policy acts every 10 ms by default: PPO learns in minutes at 100 Hz, not at 1 kHz).
Writes ``OUT/policy.zip`` (stable-baselines3) with ``OUT/policy.json`` (how it was trained),
then runs ``python -m mip_mj.sweep`` on the scenario three times: the policy
(``controller.name=policy`` at the training control period), H₂-SMC as the scenario runs it,
and H₂-SMC at the policy's control period; prints them side by side (``OUT/comparison.json``).
Not part of CI.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
import time
from pathlib import Path

import mip_mj.gym  # noqa: F401  (registers MipMj-v0)
from mip_mj.gym import RewardWeights
from mip_mj.sweep import command as sweep_command

#: The reward used for training: the defaults with position held harder (0.1 m costs 0.1 per step).
TRAINING_REWARD = {"position": 10.0}


def train(args: argparse.Namespace, overrides: list[str], out: Path) -> Path:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    class WallClock(BaseCallback):
        """Stops learning once ``--max-minutes`` of wall time have passed (a shared machine)."""

        def _on_step(self) -> bool:
            return time.perf_counter() - t0 < 60 * args.max_minutes

    torch.set_num_threads(1)  # the machine has two cores; the environments use the other
    env = make_vec_env("MipMj-v0", n_envs=args.envs, seed=args.seed,
                       env_kwargs={"scenario": args.scenario, "overrides": overrides, "reward": TRAINING_REWARD})
    model = PPO("MlpPolicy", env, seed=args.seed, n_steps=1024, batch_size=256, n_epochs=10, gamma=0.995,
                gae_lambda=0.95, learning_rate=3e-4, policy_kwargs={"net_arch": [64, 64], "log_std_init": -1.0},
                verbose=0, device="cpu")
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps, callback=WallClock(), progress_bar=False)
    wall = time.perf_counter() - t0
    trained = int(model.num_timesteps)
    path = out / "policy.zip"
    model.save(path)
    meta = {"scenario": args.scenario, "overrides": overrides, "timesteps": trained, "asked_timesteps": args.timesteps,
            "envs": args.envs,
            "seed": args.seed, "reward": vars(RewardWeights(**TRAINING_REWARD)), "train_wall_s": wall,
            "torch": torch.__version__}
    (out / "policy.json").write_text(json.dumps(meta, indent=2) + "\n")
    print(f"trained {trained} steps in {wall:.0f} s → {path}")
    return path


def sweep(args: argparse.Namespace, label: str, sets: list[str], out: Path) -> dict:
    """One robustness sweep; its summary and the median chattering / worst final error."""
    folder = out / f"sweep_{label}"
    argv = [args.scenario, "-n", str(args.episodes), "--workers", str(args.workers), "--out", str(folder)]
    for s in sets:
        argv += ["--set", s]
    code = sweep_command.main(argv)
    if code not in (0, 1):
        raise SystemExit(f"the {label} sweep stopped with exit code {code}")
    summary = json.loads((folder / "summary.json").read_text())
    with open(folder / "results.csv") as f:
        rows = list(csv.DictReader(f))
    num = [r for r in rows if r.get("chattering") not in (None, "")]
    margins = [float(r["margin"]) for r in rows if r.get("margin") not in (None, "")]
    return {"label": label, "sets": sets, "exit_code": code, "success_rate": summary["success_rate"],
            "falls": summary.get("falls"), "limit_cycles": summary.get("limit_cycles"),
            "min_margin": summary.get("min_margin"),
            "median_margin": statistics.median(margins) if margins else None,
            "p95_abs_phi_deg": summary["p95_abs_phi_deg"], "max_abs_phi_deg": summary["max_abs_phi_deg"],
            "max_final_position_error": max((float(r["final_position_error"]) for r in num), default=None),
            "median_chattering": statistics.median(float(r["chattering"]) for r in num) if num else None,
            "failures": sorted({r["reason"].split(":")[0] for r in rows if r["success"] != "True"})}


def show(value: float | None, digits: int) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="robustness")
    p.add_argument("--control-period", type=float, default=0.01, help="s, the policy's (training and sweep)")
    p.add_argument("--timesteps", type=int, default=1_000_000)
    p.add_argument("--max-minutes", type=float, default=12.0, help="stop training after this wall time")
    p.add_argument("--envs", type=int, default=4, help="environments stepped together (in this process)")
    p.add_argument("--episodes", type=int, default=64, help="episodes per sweep")
    p.add_argument("--workers", type=int, default=2, help="sweep worker processes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/ppo")
    p.add_argument("--policy", help="skip training: sweep this saved policy")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rate = f"sim.control_period={args.control_period}"
    path = Path(args.policy) if args.policy else train(args, [rate], out)
    policy = ["controller.name=policy", f"controller.params={{path: {path}}}", rate]
    results = [sweep(args, "policy", policy, out), sweep(args, "h2smc", [], out),
               sweep(args, "h2smc_at_policy_rate", [rate], out)]
    (out / "comparison.json").write_text(json.dumps(results, indent=2) + "\n")
    columns = (("success", "success_rate", 3), ("falls", "falls", 0), ("min margin", "min_margin", 3),
               ("median margin", "median_margin", 3), ("p95 |φ| °", "p95_abs_phi_deg", 2),
               ("max final err m", "max_final_position_error", 4), ("chatter N·m/s", "median_chattering", 3))
    print("\n" + f"{'':22}" + "".join(f"{head:>16}" for head, _, _ in columns))
    for r in results:
        print(f"{r['label']:22}" + "".join(f"{show(r[key], d):>16}" for _, key, d in columns))
    return 0


if __name__ == "__main__":
    sys.exit(main())
