"""Worst-case search over the scenario's parameter box: ``python -m mip_mj.falsify`` (or
``mip-mj falsify``).

``search``   the box, differential evolution over it, the evaluated episodes
``outputs``  evaluations.csv, convergence.png, worst.yaml, search.json
``command``  the command: arguments, executor, summary text, exit code
"""

from mip_mj.falsify.command import main, parse_args, summary_text
from mip_mj.falsify.outputs import write_outputs
from mip_mj.falsify.search import Search, Space, search, space_of

__all__ = ["Search", "Space", "main", "parse_args", "search", "space_of", "summary_text", "write_outputs"]
