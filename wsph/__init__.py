"""wsph: smoothed particle hydrodynamics on NVIDIA Warp.

The user-facing names: :class:`Solver`, :class:`SolverConfig` and :class:`SimulationDiverged` (:mod:`wsph.solver`),
:class:`ParticleState` (:mod:`wsph.state`), :class:`NeighbourGrid` (:mod:`wsph.neighbours`), :class:`StageWriter`
(:mod:`wsph.frames`: a solver's frames to USD, as ``wsph run`` writes them), and the modules
:mod:`~wsph.scenes`, :mod:`~wsph.kernels`, :mod:`~wsph.eos`, :mod:`~wsph.terms` and :mod:`~wsph.usd`.
"""

__version__ = "0.1.0"

from . import eos, kernels, scenes, terms, usd
from .frames import StageWriter
from .neighbours import NeighbourGrid
from .solver import SimulationDiverged, Solver, SolverConfig
from .state import ParticleState

__all__ = ["Solver", "SolverConfig", "SimulationDiverged", "ParticleState", "NeighbourGrid", "StageWriter", "scenes",
           "kernels", "eos", "terms", "usd", "__version__"]
