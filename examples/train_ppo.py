"""Train PPO on MipMj-v1 with domain randomization, ship it as a numpy MLP, sweep it.

    pip install -e '.[rl]'
    python examples/train_ppo.py [--envs 16] [--max-minutes 25] [--timesteps 20000000] [--seed 0]
                                 [--lr-decay] [--nominal] [--out runs/ppo] [--ship] [--episodes 256]
    # the shipped policy: --max-minutes 25 --lr-decay --timesteps 5500000 --out runs/ppo2
    # the nominal-robot policy: --nominal --max-minutes 25 --lr-decay --timesteps 5500000 --out runs/ppo_nominal
    #                           --ship --ship-as controllers/ppo_policy_nominal.npz

Trains stable-baselines3 PPO on :class:`mip_mj.gym.batched.BatchedMipMjEnv` (``--envs``
robots of ``MipMj-v1`` stepped in one compiled call, in this process; torch on one thread:
one core in all) on ``scenarios/learned.yaml`` (100 Hz) in 5 s episodes, each with a new ±25 %
draw of every Table 1 parameter, a random start and a random matched pulse
(:class:`mip_mj.gym.randomize.Randomization`). Every ``--eval-every`` steps the policy's
verdicts on 64 robots of the scenario itself (12 s, the 1 N·m pulse at 4.5 s; seeds 10000–10063,
not the sweep's) are measured, and the best so far is kept; ``--nominal`` trains on Table 1's
robot alone (no ±25 % draw; starts and pulses still random) and keeps the best on that robot.
``--reselect`` trains nothing: it keeps again the best of the candidates a run saved in ``--out``.
Writes ``OUT/policy.npz`` (the MLP, :class:`mip_mj.controllers.policy.Mlp`), ``OUT/policy.json``
(command, seed, steps, wall time, evaluations) and ``OUT/ppo.zip``; ``--ship`` copies the policy
and its record to ``controllers/ppo_policy.{npz,json}`` (what ``controller.name: policy`` runs;
``--ship-as`` elsewhere). Then sweeps
``--episodes`` uniform robots (master seed 2024) with the policy and prints the command.
Not part of CI.

PPO, not SAC: the simulation is cheap and the machine small, so wall time is spent best on
many robots stepped together and one batched update per rollout; SAC's gradient step per
environment step costs more here than the samples it saves.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from mip_mj import scenario as scenario_mod
from mip_mj.controllers.policy import SHIPPED_POLICY
from mip_mj.gym import V1_REWARD
from mip_mj.gym.batched import BatchedMipMjEnv
from mip_mj.gym.randomize import Randomization
from mip_mj.sim.loop import simulate
from mip_mj.sweep import command as sweep_command
from mip_mj.verdict.outcome import evaluate

SCENARIO = "learned"
#: Training episodes: 5 s (the randomized pulse starts within 0.5–4 s).
TRAIN_OVERRIDES = ["sim.duration=5.0"]
#: ``--nominal``: every training robot is Table 1's (no ±25 % draw); starts and pulses still vary.
NOMINAL_OVERRIDES = ["robot.randomize=null"]
EVAL_SEEDS = range(10_000, 10_064)


def evaluate_policy(path: Path, nominal: bool = False) -> dict:
    """The verdicts of the policy at ``path`` on the scenario's robots of :data:`EVAL_SEEDS`: the
    fraction that passes, the failed requirements, the median margin (a fall's is in [−2, −1],
    higher the later it falls), by which the best policy is kept. ``nominal``: on Table 1's robot
    only (one episode: the scenario has no other draw), so that a policy trained without domain
    randomization is also chosen without it."""
    sc = scenario_mod.load(SCENARIO, [f"controller.params={{path: {path}}}", *(NOMINAL_OVERRIDES if nominal else [])])
    outcomes = [evaluate(sc, simulate(sc, seed=s)) for s in (EVAL_SEEDS[:1] if nominal else EVAL_SEEDS)]
    failed: dict[str, int] = {}
    for o in outcomes:
        for f in o.failures:
            kind = f.split(":")[0].split(" ")[0]
            failed[kind] = failed.get(kind, 0) + 1
    return {"success": sum(o.success for o in outcomes) / len(outcomes), "failures": failed,
            "median_margin": round(float(np.median([o.margin for o in outcomes])), 4)}


def train(args: argparse.Namespace, out: Path) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from mip_mj.gym.sb3 import Sb3VecEnv, SkipPolicy, mlp_of

    torch.set_num_threads(1)
    overrides = TRAIN_OVERRIDES + (NOMINAL_OVERRIDES if args.nominal else [])
    vec = BatchedMipMjEnv(args.envs, SCENARIO, overrides, randomize=Randomization())
    env = Sb3VecEnv(vec)
    env.seed(args.seed)

    def rate(left: float) -> float:  # SB3 passes the fraction of --timesteps left
        return args.lr * (left if args.lr_decay else 1.0)

    model = PPO(SkipPolicy if args.skip else "MlpPolicy", env, seed=args.seed, n_steps=256, batch_size=512,
                n_epochs=10, gamma=0.99, gae_lambda=0.95, learning_rate=rate, clip_range=0.2, ent_coef=0.0,
                max_grad_norm=0.5, policy_kwargs={"net_arch": [64, 64], "log_std_init": args.log_std},
                verbose=args.verbose, device="cpu")
    t0, evals, best = time.perf_counter(), [], {"success": -1.0}
    cp = vec.envs[0].scenario.sim.control_period

    class Evaluate(BaseCallback):
        """Every ``--eval-every`` steps: the verdicts of the deterministic policy, the best kept."""

        def _on_step(self) -> bool:
            if self.num_timesteps - (evals[-1]["steps"] if evals else 0) >= args.eval_every:
                check(self.num_timesteps)
            return time.perf_counter() - t0 < 60 * args.max_minutes

    def check(steps: int) -> None:
        nonlocal best
        candidate = out / f"candidate_{steps}.npz"
        mlp_of(model, vec.limit, cp).save(candidate)
        score = {"steps": steps, "wall_s": round(time.perf_counter() - t0, 1),
                 **evaluate_policy(candidate, args.nominal)}
        evals.append(score)
        print(json.dumps(score), flush=True)
        if (score["success"], score["median_margin"]) > (best["success"], best.get("median_margin", -9.0)):
            best = score
            (out / "policy.npz").write_bytes(candidate.read_bytes())
            model.save(out / "ppo.zip")

    model.learn(total_timesteps=args.timesteps, callback=Evaluate(), progress_bar=False)
    check(int(model.num_timesteps))
    wall = time.perf_counter() - t0
    return {"command": "python examples/train_ppo.py " + " ".join(map(shlex.quote, sys.argv[1:])),
            "algorithm": "stable-baselines3 PPO", "seed": args.seed, "envs": args.envs,
            "ppo": {"policy": "SkipPolicy" if args.skip else "MlpPolicy", "net_arch": [64, 64], "n_steps": 256,
                    "batch_size": 512, "n_epochs": 10, "gamma": 0.99, "gae_lambda": 0.95, "lr": args.lr,
                    "lr_decay_to_0_at": args.timesteps if args.lr_decay else None, "log_std_init": args.log_std},
            "scenario": SCENARIO, "training_overrides": overrides, "nominal": args.nominal,
            "randomization": {k: (dict(v) if k == "initial" else v) for k, v in vars(Randomization()).items()},
            "reward": vars(V1_REWARD), "timesteps": int(model.num_timesteps), "train_wall_s": round(wall, 1),
            "kept": best, "evaluations": evals, "torch": torch.__version__, "threads": 1}


def sweep(episodes: int, policy: Path, out: Path) -> dict:
    """``python -m mip_mj.sweep learned -n EPISODES`` with the policy; its summary and command."""
    argv = [SCENARIO, "-n", str(episodes), "--workers", "1", "--out", str(out),
            "--set", f"controller.params={{path: {policy}}}"]
    code = sweep_command.main(argv)
    summary = json.loads((out / "summary.json").read_text())
    keys = ("success_rate", "falls", "limit_cycles", "min_margin", "p95_abs_phi_deg", "max_abs_phi_deg")
    return {"command": "python -m mip_mj.sweep " + " ".join(map(shlex.quote, argv)), "exit_code": code,
            **{k: summary.get(k) for k in keys}}


def reselect(out: Path, nominal: bool) -> dict:
    """Keep again, among the candidates a run saved in ``out`` (``candidate_STEPS.npz``), the best
    by :func:`evaluate_policy` (``nominal``: on Table 1's robot): for a run whose evaluations
    were not the ones its robots call for (a ``--nominal`` run of a version that scored on ±25 %)."""
    scores = []
    for path in sorted(out.glob("candidate_*.npz"), key=lambda p: int(p.stem.split("_")[1])):
        scores.append({"steps": int(path.stem.split("_")[1]), **evaluate_policy(path, nominal)})
        print(json.dumps(scores[-1]), flush=True)
    best = max(scores, key=lambda s: (s["success"], s["median_margin"]))
    (out / "policy.npz").write_bytes((out / f"candidate_{best['steps']}.npz").read_bytes())
    return {"command": "python examples/train_ppo.py " + " ".join(map(shlex.quote, sys.argv[1:])),
            "nominal": nominal, "evaluations": scores, "kept": best}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=16, help="robots stepped together")
    p.add_argument("--timesteps", type=int, default=20_000_000, help="at most; --lr-decay reaches 0 there")
    p.add_argument("--lr", type=float, default=5e-4, help="Adam's learning rate")
    p.add_argument("--lr-decay", action="store_true", help="decay it linearly to 0 at --timesteps")
    p.add_argument("--max-minutes", type=float, default=25.0, help="stop training after this wall time")
    p.add_argument("--eval-every", type=int, default=500_000, help="steps between evaluations")
    p.add_argument("--episodes", type=int, default=256, help="episodes of the final sweep (0: none)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log-std", type=float, default=-4.0,
                   help="initial log std of the exploration noise, in action units (−4: 0.046 N·m)")
    p.add_argument("--skip", type=int, default=1, help="1: SkipPolicy (the previous action fed to the output)")
    p.add_argument("--nominal", action="store_true",
                   help="train on Table 1's robot only (no domain randomization of the parameters)")
    p.add_argument("--verbose", type=int, default=0, help="stable-baselines3's (1: its training log)")
    p.add_argument("--out", default="runs/ppo")
    p.add_argument("--ship", action="store_true", help="copy the policy and its record into controllers/")
    p.add_argument("--ship-as", default=str(SHIPPED_POLICY), help="where --ship copies it (.npz, its .json beside)")
    p.add_argument("--reselect", action="store_true",
                   help="train nothing: keep again the best of the candidates saved in --out (see reselect)")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.reselect:
        record = json.loads((out / "policy.json").read_text())
        record["reselected"] = reselect(out, args.nominal)
        record["kept"] = record["reselected"]["kept"]
    else:
        record = train(args, out)
    if args.episodes:
        folder = out / ("sweep_reselected" if args.reselect else "sweep")
        record["sweep"] = sweep(args.episodes, out / "policy.npz", folder)
    (out / "policy.json").write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps({k: record[k] for k in ("timesteps", "train_wall_s", "kept")}, indent=2))
    if args.ship:
        target = Path(args.ship_as)
        target.write_bytes((out / "policy.npz").read_bytes())
        target.with_suffix(".json").write_text(json.dumps(record, indent=2) + "\n")
        print(f"shipped    {target} (+ .json)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
