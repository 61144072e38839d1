"""``python -m mip_mj.report``: see :mod:`mip_mj.report.command`."""

import sys

from mip_mj.report.command import main

sys.exit(main())
