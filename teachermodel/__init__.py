"""teachermodel: probabilistic models of human teachers for interactive reinforcement learning.

Heavy dependencies (JAX, NumPyro, ArviZ) are imported lazily by the modules that need them,
and importing changes no global setting: call `configure` first (64-bit floats, CPU devices
for parallel chains, the compilation cache; see `teachermodel.runtime`).
"""

from teachermodel.runtime import configure

__version__ = "0.2.0"

__all__ = ["__version__", "configure"]
