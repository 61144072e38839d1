"""The paper"s results, recomputed: ``python -m mip_mj.report [--out DIR] [--quick]``.

``build(out, quick)`` writes ``out/report.md`` and its PNG figures and returns the numbers;
``main(argv, prog=...)`` is the command line. Inside:

- :mod:`.command`: ``build`` (the sections in order) and ``main``;
- :mod:`.model`: the linear model, the MuJoCo robot against it, the H₂ gain;
- :mod:`.responses`: Figs. 4–7, Fig. 8, Fig. 9 and Table 2 on the MuJoCo robot;
- :mod:`.figures`: the matplotlib figures;
- :mod:`.runs`: scenario overrides, a scenario on the linear model, a run"s parameters;
- :mod:`.markdown`: a section"s lines and numbers, tables, pole formatting.

The paper"s printed values come only from :mod:`mip_mj.robot.paper`.
"""

from mip_mj import lazy_exports

# Each name is imported from its module when first used: importing one part of the package
# (its designs, its statistics) loads nothing else.
__getattr__, __dir__ = lazy_exports(__name__, {
    "command": ("build", "main",),
})
