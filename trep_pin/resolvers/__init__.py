"""Redundancy resolvers: base class, registry and the built-in resolvers."""

from .exact import Exact, projector_form
from .pseudoinverse import (
    Pinv,
    PinvSC,
    adjugate_apply,
    null_basis,
    nullspace_projector,
    pinv_apply,
)
from .qp import QP
from .resolver import (
    PartialSuppressionWarning,
    Resolution,
    Resolver,
    available_resolvers,
    check_redundancy,
    inspect_resolver,
    is_user_code,
    make_resolver,
    register_resolver,
    resolver_class,
)

__all__ = [
    "QP",
    "Exact",
    "PartialSuppressionWarning",
    "Pinv",
    "PinvSC",
    "Resolution",
    "Resolver",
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
]
