r"""``trep-pin resolvers``: one plain-text line per registered resolver.

Each line is the resolver's registry name, its parameters with their
defaults (from its constructor's signature; a ``None`` default that the
resolver fills in, such as a relative ``lam_rel``, with the value it takes)
and the first sentence of its docstring, the reST markup turned into plain
text (:func:`plain_text`)::

    pinv_sc(mode='damped', b_b=None, lam=None, lam_rel=0.2, ...): Pseudoinverse tracking plus ...
"""

from __future__ import annotations

import argparse
import inspect
import re

#: LaTeX commands of ``:math:`` and what they are in plain text.
SYMBOLS = {
    **dict(zip("alpha beta gamma delta epsilon zeta eta theta iota kappa lambda mu nu xi pi "
               "rho sigma tau upsilon phi chi psi omega".split(), "αβγδεζηθικλμνξπρστυφχψω")),
    **dict(zip("Gamma Delta Theta Lambda Xi Pi Sigma Phi Psi Omega".split(), "ΓΔΘΛΞΠΣΦΨΩ")),
    "varepsilon": "ε", "varphi": "φ", "cdot": "·", "times": "×", "le": "≤", "leq": "≤",
    "ge": "≥", "geq": "≥", "ne": "≠", "neq": "≠", "approx": "≈", "infty": "∞", "pm": "±",
    "to": "→", "rightarrow": "→", "partial": "∂", "nabla": "∇", "in": "∈", "sum": "Σ",
    "sqrt": "√", "|": "‖", "{": "{", "}": "}", ",": " ", ";": " ", "quad": " ", "!": "",
    "left": "", "right": "", "\\": " ",
}  # fmt: skip
#: Accents, as combining characters after their argument.
ACCENTS = {"dot": "\u0307", "ddot": "\u0308", "hat": "\u0302", "bar": "\u0304", "tilde": "\u0303"}
_ARG = r"(?:\{([^{}]*)\}|\s*(\\[A-Za-z]+|[A-Za-z0-9]))"  # {group}, one command or one letter


def _group(tex: str) -> str:
    return tex if re.fullmatch(r"[\w.]+", tex) else f"({tex})"


def math_text(tex: str) -> str:
    r"""LaTeX of a ``:math:`` role as plain text: ``\dot q = J_{vs}^{-1} v`` -> ``q̇ = J_vs^-1 v``.

    Greek letters and common operators become their characters, accents
    combining characters; fonts (``\mathrm``, ``\mathbf``, ...) are dropped;
    a sub- or superscript in braces stays in parentheses unless it is one
    word; another command keeps its name.
    """
    text = re.sub(
        rf"\\(?:math\w+|text\w*|operatorname|boldsymbol){_ARG}", lambda m: m[1] or m[2], tex
    )
    text = re.sub(
        rf"\\frac{_ARG}{_ARG}", lambda m: f"{_group(m[1] or m[2])}/{_group(m[3] or m[4])}", text
    )
    text = re.sub(
        rf"\\({'|'.join(ACCENTS)})(?![A-Za-z]){_ARG}",
        lambda m: (m[2] or m[3]) + ACCENTS[m[1]],
        text,
    )
    text = re.sub(r"([_^])\{([+-]?\w+)\}", r"\1\2", text)
    text = re.sub(r"([_^])\{([^{}]*)\}", r"\1(\2)", text)
    text = re.sub(r"(?<!\\)[{}]", "", text)
    out = []
    for token in re.findall(r"\\[A-Za-z]+|\\.|.", text, re.S):
        if token.startswith("\\"):
            if token[1:].isalpha() and out and out[-1][-1:].isascii() and out[-1][-1:].isalnum():
                out.append(" ")  # a product: G_b\Delta\xi -> G_b Δξ
            token = SYMBOLS.get(token[1:], token[1:])
        out.append(token)
    return "".join(out)


def _role(match: re.Match) -> str:
    role, content = match[1], match[2]
    if role == "math":
        return math_text(content)
    titled = re.fullmatch(r"(.*?)\s*<[^<>]*>", content, re.S)  # :func:`title <target>`
    if titled:
        return titled[1]
    return content[1:].rsplit(".", 1)[-1] if content.startswith("~") else content


def plain_text(rst: str) -> str:
    """reST as plain text on one line: roles (``:math:``, ``:class:``, ...), literals,
    emphasis and links give their text."""
    text = re.sub(r"(?::[\w.-]+)?:([\w.-]+):`([^`]*)`", _role, rst)
    text = re.sub(r"``([^`]*)``", r"\1", text)
    text = re.sub(r"`([^`<]*?)\s*(?:<[^`]*>)?`_{0,2}", r"\1", text)
    text = re.sub(r"\*\*([^*]+)\*\*|\*([^*\s][^*]*)\*", lambda m: m[1] or m[2], text)
    return " ".join(text.split())


def first_sentence(doc: str | None) -> str:
    """The first sentence of a docstring's first paragraph, as plain text."""
    paragraph = inspect.cleandoc(doc or "").split("\n\n")[0]
    text = plain_text(paragraph)
    end = re.search(r"[.!?](?=\s+[A-Z])", text)
    return text[: end.end()] if end else text


def parameters(cls: type) -> str:
    """``(mode='damped', b_b=None)``: the constructor's parameters with their defaults, a
    ``None`` one as the default instance records it (:meth:`Resolver.params`) where it does."""
    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):
        return "(...)"
    taken = {}
    if any(p.default is None for p in sig.parameters.values()):
        try:
            taken = cls().params()
        except Exception:  # noqa: BLE001 - a resolver that needs arguments: the signature alone
            taken = {}
    params = []
    for p in sig.parameters.values():
        p = p.replace(annotation=inspect.Parameter.empty)
        if p.default is None and taken.get(p.name) is not None:
            p = p.replace(default=taken[p.name])
        params.append(p)
    return str(sig.replace(parameters=params, return_annotation=inspect.Signature.empty))


def resolver_line(name: str) -> str:
    """``name(params): first sentence``, one line."""
    from ..resolvers import resolver_class

    cls = resolver_class(name)
    doc = first_sentence(cls.__doc__)
    return f"{name}{parameters(cls)}: {doc}" if doc else f"{name}{parameters(cls)}"


def add_subcommand(subparsers) -> None:
    """Add ``resolvers`` to an argparse sub-parsers object (``func=cmd_resolvers``)."""
    s = subparsers.add_parser("resolvers", help="list the registered resolvers")
    s.set_defaults(func=cmd_resolvers)


def cmd_resolvers(args: argparse.Namespace) -> int:
    """Print :func:`resolver_line` of every registered resolver."""
    from ..resolvers import available_resolvers

    for name in available_resolvers():
        print(resolver_line(name))
    return 0
