"""Redundancy resolvers: base class, registry and the built-in resolvers."""

from .exact import Exact
from .pseudoinverse import Pinv, PinvSC, nullspace_projector, pinv_apply
from .qp import QP
from .resolver import (
    Resolution,
    Resolver,
    available_resolvers,
    make_resolver,
    register_resolver,
    resolver_class,
)

__all__ = [
    "QP",
    "Exact",
    "Pinv",
    "PinvSC",
    "Resolution",
    "Resolver",
    "available_resolvers",
    "make_resolver",
    "nullspace_projector",
    "pinv_apply",
    "register_resolver",
    "resolver_class",
]
