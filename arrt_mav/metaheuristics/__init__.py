"""Pure, seeded, geometry-free update rules and box-bounded minimisers.

The modules move numpy vectors and know nothing of paths or obstacles:

- ``schedules``: the ``a`` schedules, Eq. 8 (linear) and Eq. 12 (quadratic).
- ``gwo``, ``igwo``, ``exgwo``: one-step update rules (Eqs. 4-18 of Kiani et al. 2021) and
  their optimisers.
- ``pso``, ``woa``, ``iba``: the baselines the paper compares, written from their own papers.
- ``base``: the :class:`Optimizer` protocol, :class:`MinimizeResult`, the one ``minimize``
  loop every optimiser here shares (:class:`PopulationOptimizer` driving a :class:`Search`).
- ``update_rules``: the grey wolves' one-step rules behind one signature.
- ``variants``: every variant in one table (``VARIANTS``; ``OPTIMIZERS``, ``UPDATE_RULES`` by
  name): where a new optimiser plugs in.
"""

from .base import MinimizeResult, Objective, Optimizer
from .exgwo import ExGWOOptimizer, exgwo_update
from .gwo import GWOOptimizer, encircle, gwo_update, select_leaders
from .iba import IBAOptimizer
from .igwo import IGWOOptimizer, igwo_update
from .pso import PSOOptimizer
from .schedules import A_SCHEDULES, linear_a, quadratic_a
from .variants import OPTIMIZERS, UPDATE_RULES, VARIANTS, Variant
from .woa import WOAOptimizer, woa_update

__all__ = [
    "A_SCHEDULES",
    "OPTIMIZERS",
    "ExGWOOptimizer",
    "GWOOptimizer",
    "IBAOptimizer",
    "IGWOOptimizer",
    "MinimizeResult",
    "Objective",
    "Optimizer",
    "PSOOptimizer",
    "UPDATE_RULES",
    "VARIANTS",
    "Variant",
    "WOAOptimizer",
    "encircle",
    "exgwo_update",
    "gwo_update",
    "igwo_update",
    "linear_a",
    "quadratic_a",
    "select_leaders",
    "woa_update",
]
