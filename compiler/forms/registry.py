"""The registry of model forms: :class:`Form`, :func:`register` and the lookups. Each form's module
registers itself here when :mod:`compiler.forms` imports it; this module imports no form."""

from __future__ import annotations

from typing import Callable, Iterable

import attrs

from ..errors import InputError
from ..graph import CalculatingGraph
from ..mechanism import Mechanism

Former = Callable[[Mechanism], CalculatingGraph]


@attrs.frozen
class Form:
    """One method for model generation: its ``name``, a one-line ``summary``, the kinds of output
    its graph gives (``gives``, plus ``closed_chain`` for a mechanism with a loop) and its former."""

    name: str
    summary: str
    gives: tuple[str, ...]
    former: Former = attrs.field(repr=False)
    closed_chain: tuple[str, ...] = ()
    floating: bool = False
    """Whether the form models a floating base (Pinocchio's free-flyer)."""

    def outputs(self, mech: Mechanism | None = None) -> tuple[str, ...]:
        """The kinds of output of this form's graph for ``mech``."""
        if mech is not None and mech.loops:
            return self.gives + self.closed_chain
        return self.gives

    def form(self, mech: Mechanism) -> CalculatingGraph:
        """The starting calculating graph of ``mech``, with ``meta["form"]`` naming this form. A
        floating base is an input error for a form that does not model one, naming those that do."""
        if mech.floating and not self.floating:
            which = ", ".join(f.name for f in FORMS.values() if f.floating)
            raise InputError(f"the form '{self.name}' does not model a floating base (the forms that "
                             f"do: {which}); use one of them, or --base fixed", file="--form",
                             element=mech.source or mech.name)
        if mech.floating and mech.loops:
            raise InputError("a closed chain ([[loop]]) on a floating base is not modelled yet; "
                             "remove the loop, or use --base fixed", file=mech.source or mech.name,
                             key="loop")
        graph = self.former(mech)
        graph.meta["form"] = self.name
        return graph


FORMS: dict[str, Form] = {}
"""Every registered form, by name."""

DEFAULT_FORM = "closed"


def register(name: str, summary: str, gives: Iterable[str], closed_chain: Iterable[str] = (),
             floating: bool = False) -> Callable[[Former], Former]:
    """Register a former (a function Mechanism → CalculatingGraph) as the form ``name``
    (``floating``: it models a floating base too)."""

    def wrap(former: Former) -> Former:
        if name in FORMS:
            raise ValueError(f"form '{name}' is registered twice")
        FORMS[name] = Form(name, summary, tuple(gives), former, tuple(closed_chain), floating)
        return former

    return wrap


def get_form(name: str, where: str = "--form") -> Form:
    """The form called ``name``; an unknown name is an input error that lists the known ones."""
    try:
        return FORMS[name]
    except KeyError:
        raise InputError(f"unknown form '{name}' (known: {', '.join(FORMS)})", file=where) from None


def form_model(mech: Mechanism, form: str = DEFAULT_FORM) -> CalculatingGraph:
    """Form the starting calculating graph of ``mech`` by the form ``form`` (default: closed)."""
    return get_form(form).form(mech)


def form_of(graph: CalculatingGraph) -> str:
    """The name of the form that made ``graph`` (a graph stored before forms existed is closed)."""
    return str(graph.meta.get("form", DEFAULT_FORM))
