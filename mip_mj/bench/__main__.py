import sys

from mip_mj.bench.command import main

sys.exit(main())
