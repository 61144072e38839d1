"""Robustness sweeps over parameter draws: ``python -m mip_mj.sweep`` (or ``mip-mj sweep``).

One module a job:

``designs``     which parameter set and seed each episode gets (seeds, uniform / corners / LHS)
``task``        one episode → its results row
``executors``   local worker processes, Ray
``results``     the output folder: sweep.json, episodes.jsonl, results.csv, summary.json; resume
``statistics``  percentiles, settling time, the verdict, the worst episodes (smallest margin)
``standalone``  one episode written out as a scenario that reproduces it
``figures``     the PNG figures
``command``     the command: arguments, progress, orchestration, summary text, worst-episode logs
"""

from mip_mj.sweep.command import Plan, log_worst, main, parse_args, summary_text
from mip_mj.sweep.designs import Factors, design, episode_scenario, episode_seeds
from mip_mj.sweep.executors import run_local, run_ray
from mip_mj.sweep.figures import write_figures
from mip_mj.sweep.progress import Progress
from mip_mj.sweep.results import COLUMNS, METRIC_KEYS, prepare_out, write_csv
from mip_mj.sweep.standalone import scenario_yaml, standalone_scenario, write_scenario
from mip_mj.sweep.statistics import margin, percentile, settle, summarize, worst
from mip_mj.sweep.task import Task, run_episode

__all__ = [
    "COLUMNS", "METRIC_KEYS", "Factors", "Plan", "Progress", "Task", "design", "episode_scenario", "episode_seeds",
    "log_worst", "main", "margin", "parse_args", "percentile", "prepare_out", "run_episode", "run_local", "run_ray",
    "scenario_yaml", "settle", "standalone_scenario", "summarize", "summary_text", "worst", "write_csv",
    "write_figures", "write_scenario",
]
