"""magbearing: control of magnetic bearings, from model to embedded controller."""

__version__ = "0.1.0"
