"""A plug-in module of faulty controllers for the fault tests and ``docs/fault_table.py``.

Copied into a temporary folder and named with ``--plugin faultplug``; never imported from
here. Tokens are files in ``$FAULT_DIR`` (default: the current folder): importing creates
``imported``; of the episodes of ``Faulty``, the first to claim ``hang`` hangs and the first
to claim ``die`` ends its process.
"""

import multiprocessing
import os
import time

import numpy as np

from mip_mj.controllers.h2 import H2StateFeedback

TOKENS = os.environ.get("FAULT_DIR", ".")
open(os.path.join(TOKENS, "imported"), "a").close()


def _claim(name):
    try:
        os.close(os.open(os.path.join(TOKENS, name), os.O_CREAT | os.O_EXCL))
        return True
    except FileExistsError:
        return False


class Plain(H2StateFeedback):
    pass


class Raises(H2StateFeedback):
    def __call__(self, t, x, r):
        if t >= 0.2:
            raise RuntimeError("boom")
        return super().__call__(t, x, r)


class WrongShape(H2StateFeedback):
    def __call__(self, t, x, r):
        return np.zeros(3) if t >= 0.2 else super().__call__(t, x, r)


class Faulty(H2StateFeedback):
    def reset(self):
        super().reset()
        self.fault = "hang" if _claim("hang") else "die" if _claim("die") else None

    def __call__(self, t, x, r):
        if self.fault == "hang" and t >= 0.1:
            time.sleep(1e6)
        if self.fault == "die" and t >= 0.1:
            os._exit(7)
        return super().__call__(t, x, r)


class DiesInDesign(H2StateFeedback):
    """Ends a sweep worker while it is being designed there (its batch's set-up)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if multiprocessing.parent_process() is not None:
            os._exit(9)
