"""``python -m mip_mj.sweep ...``: the sweep command (mip_mj.sweep.command)."""

import sys

from mip_mj.sweep.command import main

sys.exit(main())
