"""Physical constants (SI units), defined once for the whole package."""

GRAVITY_MPS2 = 9.80665
"""Standard gravity [m/s^2] (ISO 80000-3)."""
