"""cosot: co-simulation toolchain for whole-body humanoid control."""

__version__ = "0.1.0"
