"""``python -m mip_mj.falsify ...``: the worst-case search command (mip_mj.falsify.command)."""

import sys

from mip_mj.falsify.command import main

sys.exit(main())
