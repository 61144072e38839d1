"""Experiment designs: which parameter set and seed each sweep episode gets.

Seeds are spawned from the master seed, so an episode's seed depends on its index only (not on
``n``, the number of workers or the order episodes finish in). A design's factors multiply the
scenario's own parameters (dimensionless, ×nominal); ``uniform`` has none: each episode draws its
parameters from its own seed, exactly as ``python -m mip_mj.run --seed``.
"""

from __future__ import annotations

import itertools

import numpy as np

from mip_mj.robot.params import MipParams
from mip_mj.scenario import Randomize, Scenario, Sweep, with_values
from mip_mj.scenario.draws import episode_params

#: Per episode: the factors (×nominal) of the varied parameters, or None (``uniform``); a worst-case
#: search's candidates also carry scenario values by their dotted ``--set`` keys (``initial.phi``).
Factors = dict[str, float] | None
#: A candidate that sets a key under this one searches the DC motors' constants itself.
MOTOR_MISMATCH = "actuator.motor.mismatch."


def episode_seeds(master: int, n: int) -> list[int]:
    """Episode i's seed, spawned from the master seed (independent of n's split)."""
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(master).spawn(n)]


def latin_hypercube(n: int, d: int, seed: int) -> np.ndarray:
    """``n`` points of a scrambled Latin hypercube in [0, 1)^d: in every dimension one point in
    each of the n strata [j/n, (j+1)/n). The points of ``scipy.stats.qmc.LatinHypercube(d=d,
    seed=seed).random(n)`` (its base algorithm on ``numpy.random.default_rng(seed)``, as scipy
    1.17 seeds it; tested against it), without scipy.stats' 0.4–0.7 s import, and the same
    whatever scipy's version (older ones seeded a RandomState)."""
    rng = np.random.default_rng(seed)
    offsets = rng.uniform(size=(n, d))
    strata = np.tile(np.arange(1, n + 1), (d, 1))
    for row in strata:
        rng.shuffle(row)
    return (strata.T - offsets) / n


def design(sweep: Sweep, master: int, n: int) -> list[Factors]:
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
        rows = (2 * latin_hypercube(n, k, master) - 1).tolist()
    return [{name: 1.0 + f * v for name, v in zip(sweep.names, row, strict=True)} for row in rows]


def episode_scenario(sc: Scenario, sweep: Sweep, seed: int, factors: Factors) -> tuple[Scenario, MipParams]:
    """One sweep episode: its scenario and the parameter set it runs on. ``uniform``: the
    sweep's seeded ±fraction draw (as ``mip_mj.run --seed``); a design: its factors times the
    scenario's own parameters. The controller is always designed on the scenario's nominal.
    Factors that set the motors' ``mismatch`` (a worst-case search of ``falsify.ranges`` on
    them) make those the motors' constants: their per-episode draw is off, so that a range is
    the motors' box, not a spread on top of one fixed draw."""
    rnd = Randomize(fraction=sweep.fraction, names=sweep.names) if factors is None else None
    ep = sc.model_copy(update={"robot": sc.robot.model_copy(update={"randomize": rnd}), "seed": seed})
    values = {k: v for k, v in (factors or {}).items() if "." in k}
    if any(k.startswith(MOTOR_MISMATCH) for k in values):
        motor = ep.actuator.motor.model_copy(update={"randomize": None})
        ep = ep.model_copy(update={"actuator": ep.actuator.model_copy(update={"motor": motor})})
    if values:
        ep = with_values(ep, values)
    scale = {k: v for k, v in factors.items() if "." not in k} if factors is not None else None
    params = episode_params(ep, seed) if scale is None else ep.base_params().scaled(scale)
    return ep, params
