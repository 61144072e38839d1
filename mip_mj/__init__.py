"""mip-mj: a MuJoCo testbed for robust balance control of a mobile inverted pendulum."""

__version__ = "0.1.0"
