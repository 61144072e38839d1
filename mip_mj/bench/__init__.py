"""``python -m mip_mj.bench``: what the hot path costs, each figure beside its floor measured in
the same run. :mod:`.command` the command; :mod:`.timing` paired timing and the bare
``mj_step`` loop; :mod:`.replay` an episode"s physics replayed open loop; :mod:`.sweep` a
sweep worker"s costs."""

from mip_mj import lazy_exports

__getattr__, __dir__ = lazy_exports(__name__, {"command": ("main",)})
