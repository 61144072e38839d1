"""The robot model, shipped as package data (``mip_mj.models``): see mip.xml."""
