"""wsph: smoothed particle hydrodynamics on NVIDIA Warp."""

__version__ = "0.1.0"
