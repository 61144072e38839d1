"""Worst-case search over the scenario"s parameter box: ``python -m mip_mj.falsify`` (or
``mip-mj falsify``).

``search``   the box, differential evolution over it, the evaluated episodes
``outputs``  evaluations.csv, convergence.png, worst.yaml, search.json
``command``  the command: arguments, executor, summary text, exit code
"""

from mip_mj import lazy_exports

# Each name is imported from its module when first used: importing one part of the package
# (its designs, its statistics) loads nothing else.
__getattr__, __dir__ = lazy_exports(__name__, {
    "command": ("main", "parse_args", "summary_text",),
    "outputs": ("write_outputs",),
    "search": ("Search", "Space", "search", "space_of",),
})
