"""Every optimiser variant in one table: the seam where an optimiser plugs in.

A row names a variant and gives its box-bounded minimiser (the :class:`~.base.Optimizer` that
searches waypoints directly, with its default parameters: Table 6 of Kiani et al. 2021 where
the paper gives them) and, for the grey wolves, the one-step update rule and default ``a``
schedule that a caller running its own loop drives (Adapted-RRT moves segment lengths, not
waypoints). The planners take their variant names from here alone: ``planners/waypoint_meta``
registers a planner for every row (``gwo`` ... ``iba``), ``planners/adapted_rrt`` one for every row
with an update rule (``adapted-rrt-gwo`` ...). A new optimiser is one new row.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .base import Optimizer
from .exgwo import ExGWOOptimizer
from .gwo import GWOOptimizer
from .iba import IBAOptimizer
from .igwo import IGWOOptimizer
from .pso import PSOOptimizer
from .update_rules import UpdateRule, exgwo_rule, gwo_rule, igwo_rule
from .woa import WOAOptimizer

__all__ = ["OPTIMIZERS", "RULE_VARIANTS", "UPDATE_RULES", "VARIANTS", "Variant"]


@dataclass(frozen=True)
class Variant:
    name: str
    optimizer: Callable[[], Optimizer]  # a minimiser with its default parameters
    update_rule: UpdateRule | None = None  # one step of the pack, for callers with their own loop
    a_schedule: str | None = None  # the rule's default ``a`` schedule (the optimiser's default too)
    reads_mean_of: bool = False  # takes the Eqs. 15 / 18 reading (``mean_of``: "new" or "current")


VARIANTS: dict[str, Variant] = {v.name: v for v in (
    Variant("gwo", GWOOptimizer, gwo_rule, "linear"),
    Variant("igwo", IGWOOptimizer, igwo_rule, "quadratic", reads_mean_of=True),
    Variant("exgwo", ExGWOOptimizer, exgwo_rule, "linear", reads_mean_of=True),
    Variant("pso", PSOOptimizer),
    Variant("woa", WOAOptimizer),
    Variant("iba", IBAOptimizer),
)}

#: name -> a factory of the variant's optimiser with its default parameters.
OPTIMIZERS: dict[str, Callable[[], Optimizer]] = {name: v.optimizer for name, v in VARIANTS.items()}
#: name -> the one-step update rule, for the variants that have one (the grey wolves).
UPDATE_RULES: dict[str, UpdateRule] = {name: v.update_rule for name, v in VARIANTS.items() if v.update_rule}
#: The variants a caller can drive step by step (Adapted-RRT's), in table order.
RULE_VARIANTS: tuple[str, ...] = tuple(UPDATE_RULES)
