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
    base: str | None = None
    """The form whose graph this one transforms (:mod:`.transformations`), None for a form of the
    mechanism itself."""
    specialise: "Callable[[str], Form] | None" = attrs.field(default=None, repr=False, eq=False)
    """For a transformation that takes an argument, ``NAME:ARG``: the form of that argument (an
    input error naming what is wrong with it)."""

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
        graph = self.former(mech)
        graph.meta["form"] = self.name
        return graph


class FormTable(dict):
    """Every registered form, by name (the keys, in the order they were registered); a
    transformation's form of an argument, ``NAME:ARG``, is found too (made on first use), so that
    ``in``, ``[]`` and ``get`` know it wherever a form is looked up."""

    def __init__(self) -> None:
        super().__init__()
        self.made: dict[str, Form] = {}

    def resolve(self, name: str, where: str = "--form") -> Form:
        """The form ``name``; an unknown one is an input error that lists the known ones, and a bad
        argument of a transformation one that says what is wrong with it."""
        if dict.__contains__(self, name):
            return dict.__getitem__(self, name)
        if name in self.made:
            return self.made[name]
        head, sep, arg = str(name).partition(":")
        form = dict.get(self, head)
        if not sep or form is None or form.specialise is None:
            raise InputError(f"unknown form '{name}' (known: {', '.join(self)})", file=where)
        try:
            made = form.specialise(arg)
        except InputError as exc:
            raise InputError(exc.message, file=where) from None
        self.made[name] = made
        return made

    def __missing__(self, name: str) -> Form:
        try:
            return self.resolve(name)
        except InputError:
            raise KeyError(name) from None

    def __contains__(self, name: object) -> bool:
        try:
            self.resolve(name)  # type: ignore[arg-type]
            return True
        except (InputError, TypeError):
            return False

    def get(self, name, default=None):  # type: ignore[override]
        return self[name] if name in self else default


FORMS: FormTable = FormTable()
"""Every registered form, by name (and the forms of a transformation's argument, ``NAME:ARG``)."""

DEFAULT_FORM = "closed"


def register(name: str, summary: str, gives: Iterable[str], closed_chain: Iterable[str] = (),
             floating: bool = False) -> Callable[[Former], Former]:
    """Register a former (a function Mechanism → CalculatingGraph) as the form ``name``
    (``floating``: it models a floating base too)."""

    def wrap(former: Former) -> Former:
        register_form(Form(name, summary, tuple(gives), former, tuple(closed_chain), floating))
        return former

    return wrap


def register_form(form: Form) -> None:
    """Register ``form`` under its name (a transformation, :mod:`.transformations`, builds its
    :class:`Form` itself)."""
    if dict.__contains__(FORMS, form.name):
        raise ValueError(f"form '{form.name}' is registered twice")
    dict.__setitem__(FORMS, form.name, form)


def get_form(name: str, where: str = "--form") -> Form:
    """The form called ``name``; an unknown name is an input error that lists the known ones."""
    return FORMS.resolve(name, where)


def form_model(mech: Mechanism, form: str = DEFAULT_FORM) -> CalculatingGraph:
    """Form the starting calculating graph of ``mech`` by the form ``form`` (default: closed)."""
    return get_form(form).form(mech)


def form_of(graph: CalculatingGraph) -> str:
    """The name of the form that made ``graph`` (a graph stored before forms existed is closed)."""
    return str(graph.meta.get("form", DEFAULT_FORM))
