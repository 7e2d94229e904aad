"""SMGDiff-RT: real-time soccer motion generation with two-stage diffusion."""
__version__ = "0.1.0"
