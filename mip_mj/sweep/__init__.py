"""Robustness sweeps over parameter draws: ``python -m mip_mj.sweep`` (or ``mip-mj sweep``).

One module a job:

``designs``     which parameter set and seed each episode gets (seeds, uniform / corners / LHS)
``task``        one episode → its results row
``executors``   local worker processes, Ray
``results``     the output folder: sweep.json, episodes.jsonl, results.csv, summary.json; resume
``statistics``  percentiles, settling time, the verdict, the worst episodes (smallest margin)
``standalone``  one episode written out as a scenario that reproduces it
``figures``     the PNG figures
``worst_logs``  the worst episodes re-run with their logs, beside the figures
``command``     the command: arguments, progress, orchestration, summary text, worst-episode logs
"""

from mip_mj import lazy_exports

# Each name is imported from its module when first used: importing one part of the package
# (its designs, its statistics) loads nothing else.
__getattr__, __dir__ = lazy_exports(__name__, {
    "command": ("Plan", "main", "parse_args", "summary_text",),
    "designs": ("Factors", "design", "episode_scenario", "episode_seeds",),
    "executors": ("run_local", "run_ray",),
    "figures": ("write_figures",),
    "progress": ("Progress",),
    "results": ("COLUMNS", "METRIC_KEYS", "prepare_out", "write_csv",),
    "standalone": ("scenario_yaml", "standalone_scenario", "write_scenario",),
    "statistics": ("margin", "percentile", "settle", "summarize", "worst",),
    "task": ("Task", "run_episode",),
    "worst_logs": ("log_worst",),
})
