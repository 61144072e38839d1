"""mip-mj: a MuJoCo testbed for robust balance control of a mobile inverted pendulum."""

import os

__version__ = "0.1.0"

# Rerun's Rust logger prints its own lines when its file sink cannot write (a full disk); the
# commands report that failure as one line (mip_mj.logs.rrd_flush), so that crate stays quiet
# unless RUST_LOG says otherwise. Set before anything imports rerun.
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding=off")
