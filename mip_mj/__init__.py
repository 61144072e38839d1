"""mip-mj: a MuJoCo testbed for robust balance control of a mobile inverted pendulum."""

import os

__version__ = "0.1.0"

# Rerun's Rust logger prints its own lines when its file sink cannot write (a full disk); the
# commands report that failure as one line (mip_mj.logs.rrd_flush), so that crate stays quiet
# unless RUST_LOG says otherwise. Set before anything imports rerun.
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding=off")

# OpenBLAS's threads spin on the other core for a while after each BLAS call, even on this
# project's 6×6 matrices: in a 60 s logged run that was ~0.1 s of the core Rerun's encoder
# threads (or a sweep's other worker) need. One BLAS thread, unless OPENBLAS_NUM_THREADS says
# otherwise; it takes effect only when numpy is imported after mip_mj (as by every command).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
