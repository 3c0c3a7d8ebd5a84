"""teachermodel: probabilistic models of human teachers for interactive reinforcement learning.

Heavy dependencies (JAX, NumPyro, ArviZ) are imported lazily by the modules that need them.
"""

__version__ = "0.2.0"

__all__ = ["__version__"]
