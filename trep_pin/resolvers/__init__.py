"""Redundancy resolvers: the interface, the registry, the shared linear forms and the
built-in resolvers (``pinv``, ``pinv_sc``, ``exact``, ``qp``, ``dls``, ``exact_dls``, ``rns``,
``wpinv``)."""

from .base import Gains, PartialSuppressionWarning, Resolution, Resolver, check_redundancy
from .command import solve_step
from .dls import DLS, ExactDLS
from .exact import Exact
from .forms import adjugate_apply, null_basis, nullspace_projector, pinv_apply, projector_form
from .priority import ReactionNullSpace, WeightedPinv
from .pseudoinverse import Pinv, PinvSC
from .qp import QP
from .registry import (
    available_resolvers,
    inspect_resolver,
    is_user_code,
    make_resolver,
    register_resolver,
    resolver_class,
)

__all__ = [
    "DLS",
    "QP",
    "Exact",
    "ExactDLS",
    "Gains",
    "PartialSuppressionWarning",
    "Pinv",
    "PinvSC",
    "ReactionNullSpace",
    "Resolution",
    "Resolver",
    "WeightedPinv",
    "adjugate_apply",
    "available_resolvers",
    "check_redundancy",
    "inspect_resolver",
    "is_user_code",
    "make_resolver",
    "null_basis",
    "nullspace_projector",
    "pinv_apply",
    "projector_form",
    "register_resolver",
    "resolver_class",
    "solve_step",
]
