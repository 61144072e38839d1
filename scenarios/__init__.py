"""The shipped scenarios, as package data (``mip_mj.scenarios``): ``mip-mj run --list``."""
