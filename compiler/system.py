"""Polynomial systems: the starting calculating graph of named expressions over inputs.

The paper ends by noting that its procedure "can also be applied on non-robotic systems
represented by polynomial expressions". A *system* is a set of named expressions over declared
inputs and parameters, with exact rational coefficients, integer powers, and the sine and cosine of
inputs or of integer combinations of inputs; its outputs are the names it lists as outputs. It is
read from a file (:mod:`compiler.system_file`) or converted from SymPy expressions
(:func:`calcgraph.from_sympy`); both call the one :class:`SystemBuilder` here, so they give the
same starting calculating graph, and every pass, ``--verify``, the store, the printout, ``query``
and the code targets apply to it as to a form's graph:

* an input is a type-2 variable: a coordinate of the graph, numbered in the order the inputs are
  declared (the emitted code reads it from ``x``, :data:`INPUT_ARRAY`);
* a parameter with a value is a type-1 variable with that exact value; one without is a symbol
  (symbolic modelling: the code computes the constants of a parameter set once);
* a named expression is a type-3 variable. An expression is kept as it is written, never
  expanded (``expand`` does that): each sum of more than one term that is multiplied or raised
  to a power is a variable of its own, ``NAME.k`` (the k-th such sum of the named expression NAME;
  identical small sums are one variable), and a power X^k with k > 2 is the product of the squares
  ``X^2``, ``X^4``, ... that its binary digits name (repeated squaring, as the paper's rule counts
  a power);
* the sine or cosine of an input is a sine or cosine of that coordinate; of an integer
  combination of inputs, of an angle variable ``x+y`` (a formula of the inputs), its first
  coefficient positive (``sin(y-x)`` is ``-sin(x-y)``), as the ``trig`` pass makes angle sums.

Numbers stay exact (fractions) throughout. The graph's ``meta`` says what it is: ``form`` is
``system``, ``dof`` the number of inputs, ``inputs`` their names, ``theta`` the parameters without
a value, and the declared array ``out`` lists the outputs in order (what ``NAME_eval(x, out)``
fills, :mod:`backends`).
"""

from __future__ import annotations

import hashlib
import re
from fractions import Fraction
from typing import Iterable, Sequence

from . import budget
from .graph import Addend, CalculatingGraph, Func, VarType

FORM = "system"
"""``meta["form"]`` of a system's graph (it is no form of a mechanism: see :mod:`compiler.forms`)."""

INPUT_ARRAY = "x"
"""The argument array the emitted code reads a system's inputs from (``meta["input_array"]``)."""

OUTPUT_ARRAY = "out"
"""The declared array of a system's outputs, in order (``meta["arrays"]``)."""

MAX_EXPONENT = 1000
"""The largest power of a variable, in a term as written or after folding powers of powers."""

MAX_BITS = 65536
"""The largest size in bits of a number folded from the constants as written (x^k of a number)."""

MEMO_TERMS = 64
"""Sums of at most this many terms written twice are one variable."""

KEYWORDS = frozenset({"input", "parameter", "output", "sin", "cos"})
"""Words that are not names."""

NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
"""A name of an input, a parameter or an expression: a letter, then letters, digits and ``_``."""

Mono = tuple[tuple[str, int], ...]
"""A monomial: (variable code, exponent) factors, sorted by code."""
Lin = dict[Mono, Fraction]
"""A sum of terms over variable codes: monomial → coefficient (the constant term is ``()``)."""


class Outside(Exception):
    """An expression outside the class of polynomial systems, or a system that is not well formed.

    ``where`` locates it for the reader that raised it (a position in a file, a SymPy
    sub-expression); ``owner`` is the named expression it belongs to, if any."""

    def __init__(self, message: str, where: object = None, owner: str | None = None):
        super().__init__(message)
        self.message = message
        self.where = where
        self.owner = owner


def is_constant(lin: Lin) -> bool:
    return all(not m for m in lin)


def constant_of(lin: Lin) -> Fraction:
    return lin.get((), Fraction(0))


def _bits(c: Fraction) -> int:
    return abs(c.numerator).bit_length() + c.denominator.bit_length()


def _bounded(c: Fraction) -> Fraction:
    if _bits(c) > MAX_BITS:
        raise Outside(f"a number of more than {MAX_BITS} bits (the limit of the constants a system "
                      "may fold)")
    return c


def combination_text(combo: Sequence[tuple[str, int]]) -> str:
    """An integer combination of inputs as it is written: ``x+y``, ``2*x-y``."""
    out = ""
    for name, k in combo:
        sign = "-" if k < 0 else ("+" if out else "")
        out += sign + (f"{abs(k)}*" if abs(k) != 1 else "") + name
    return out


class SystemBuilder:
    """Builds the starting calculating graph of a system, declaration by declaration.

    A reader declares the inputs and the parameters, then for each named expression calls
    :meth:`begin`, builds the expression with the operations below (each returns a :data:`Lin`)
    and passes it to :meth:`define`, and ends with :meth:`finish` and the outputs. An expression may
    use a name defined later. Whatever is outside the class raises :class:`Outside`."""

    def __init__(self, name: str):
        self.graph = CalculatingGraph(name)
        self.kind: dict[str, str] = {}  # name -> "input", "parameter" or "expression"
        self.inputs: list[str] = []
        self.symbols: list[str] = []
        self.defined: dict[str, object] = {}  # expression -> where it was defined
        self.refs: dict[str, dict[str, object]] = {}  # expression -> expressions it uses -> where
        self.pending: dict[str, object] = {}  # expressions used before they are defined -> where first
        self.owner: str | None = None
        self._atoms: dict[frozenset, str] = {}
        self._serial: dict[str, int] = {}
        self._sums: dict[str, str] = {}  # the variables of sums: code -> owner
        self._digest: dict[str, str] = {}  # code -> a digest of its sum (in the digests of the sums it uses)
        self._ops = 0

    # ---------------------------------------------------------------- declarations
    def _new(self, name: str, kind: str) -> None:
        if not NAME.fullmatch(name):
            raise Outside(f"'{name}' is not a name (a letter, then letters, digits and _)")
        if name in KEYWORDS:
            raise Outside(f"'{name}' is a keyword, not a name")
        if name in self.pending and kind != "expression":
            raise Outside(f"'{name}' is used before it is declared as {self._article(kind)}: declare "
                          "the inputs and parameters before the expressions that use them",
                          self.pending[name])
        if name in self.kind:
            raise Outside(f"'{name}' is declared twice (as {self._article(self.kind[name])} and as "
                          f"{self._article(kind)})")
        self.kind[name] = kind

    @staticmethod
    def _article(kind: str) -> str:
        return {"input": "an input", "parameter": "a parameter", "expression": "an expression"}[kind]

    def add_input(self, name: str) -> None:
        self._new(name, "input")
        self.graph.add_coordinate(name, len(self.inputs))
        self.inputs.append(name)

    def add_parameter(self, name: str, value: Fraction | None) -> None:
        self._new(name, "parameter")
        self.graph.add_parameter(name, value)
        if value is None:
            self.symbols.append(name)

    def _declare(self, name: str) -> None:
        self._new(name, "expression")
        self.graph.add_formula(name, [])
        self.refs[name] = {}

    def begin(self, name: str) -> None:
        """Start building the expression of ``name`` (its sums are named after it). A name may be
        used before its expression is defined."""
        kind = self.kind.get(name)
        if kind is None:
            self._declare(name)
        elif kind != "expression":
            raise Outside(f"'{name}' is {self._article(kind)}; it has no expression")
        elif name in self.defined:
            raise Outside(f"'{name}' is defined twice")
        self.owner = name

    def define(self, name: str, lin: Lin, where: object = None) -> None:
        """The expression of ``name`` (after :meth:`begin`) is ``lin``."""
        self.graph.set_formula(name, self._addends(lin))
        self.defined[name] = where
        self.pending.pop(name, None)
        self.owner = None

    # ---------------------------------------------------------------- operations
    def _tick(self, n: int = 1) -> None:
        """Poll the budget now and then (forming the model runs under it, compiler.budget)."""
        self._ops += n
        if self._ops >= 4096:
            self._ops = 0
            budget.check()

    @staticmethod
    def const(value: Fraction | int) -> Lin:
        value = Fraction(value)
        return {(): value} if value else {}

    def name(self, name: str, where: object = None) -> Lin:
        """The variable ``name``: an input, a parameter or a named expression (one not defined yet
        must be defined before :meth:`finish`)."""
        if name in KEYWORDS:
            raise Outside(f"'{name}' is a keyword, not a name", where)
        kind = self.kind.get(name)
        if kind is None:
            self._declare(name)
            self.pending[name] = where
            kind = "expression"
        if kind == "expression" and self.owner is not None:
            self.refs[self.owner].setdefault(name, where)
        self._tick()
        return {((name, 1),): Fraction(1)}

    def add_into(self, acc: Lin, lin: Lin, sign: int = 1) -> Lin:
        """``acc`` + sign·``lin``, in place (a sum of many terms is built in linear time)."""
        for m, c in lin.items():
            v = acc.get(m, 0) + (c if sign > 0 else -c)
            if v:
                acc[m] = v
            else:
                acc.pop(m, None)
        self._tick(len(lin))
        return acc

    def scale(self, lin: Lin, c: Fraction) -> Lin:
        if not c:
            return {}
        return {m: _bounded(v * c) for m, v in lin.items()}

    def _monomial(self, lin: Lin) -> tuple[Fraction, Mono]:
        """``lin`` as one term c·m: itself if it has one term, else 1·(the variable of the sum)."""
        if len(lin) == 1:
            ((m, c),) = lin.items()
            return c, m
        code, sign = self._atom(lin)
        return Fraction(sign), ((code, 1),)

    def product(self, factors: Iterable[Lin]) -> Lin:
        """The product of ``factors`` as written: a sum of several terms is multiplied as one
        variable, not expanded; a number times one such sum alone keeps the sum whole (by ±1,
        its terms change sign)."""
        coef = Fraction(1)
        exps: dict[str, int] = {}
        sums: list[Lin] = []
        n = 0
        for f in factors:
            n += 1
            if not f:
                return {}
            if len(f) > 1:
                sums.append(f)
                continue
            ((m, c),) = f.items()
            if c != 1:
                coef = _bounded(coef * c)
            for code, e in m:
                exps[code] = exps.get(code, 0) + e
        self._tick(n)
        if len(sums) == 1 and not exps:
            if coef == 1 or coef == -1:
                return self.scale(sums[0], coef)
        for f in sums:
            code, sign = self._atom(f)
            coef = -coef if sign < 0 else coef
            exps[code] = exps.get(code, 0) + 1
        for code, e in exps.items():
            if e > MAX_EXPONENT:
                raise Outside(f"a power of '{code}' above {MAX_EXPONENT}")
        return {tuple(sorted(exps.items())): coef}

    def reciprocal(self, b: Lin) -> Lin:
        """1/b for a non-zero number b (a factor of a product); anything else is outside the class."""
        if not is_constant(b):
            raise Outside("a division by a variable (a system is polynomial: divide by numbers only)")
        c = constant_of(b)
        if not c:
            raise Outside("a division by zero")
        return self.const(1 / c)

    def power(self, a: Lin, k: int) -> Lin:
        """a^k for a whole number 0 ≤ k ≤ :data:`MAX_EXPONENT`."""
        self._tick()
        if k < 0:
            raise Outside("a negative power (a division: a system is polynomial)")
        if k > MAX_EXPONENT:
            raise Outside(f"a power above {MAX_EXPONENT}")
        if k == 0:
            return self.const(1)
        if k == 1 or not a:
            return dict(a)
        c, m = self._monomial(a)
        if _bits(c) * k > MAX_BITS:
            raise Outside(f"a number of more than {MAX_BITS} bits (the limit of the constants a system "
                          "may fold)")
        exps = tuple((code, e * k) for code, e in m)
        for code, e in exps:
            if e > MAX_EXPONENT:
                raise Outside(f"a power of '{code}' above {MAX_EXPONENT}")
        return {exps: c ** k}

    def trig(self, func: str, angle: Lin) -> Lin:
        """sin or cos of ``angle``, an integer combination of inputs."""
        combo: dict[str, int] = {}
        for m, c in angle.items():
            if not (len(m) == 1 and m[0][1] == 1 and self.kind.get(m[0][0]) == "input"
                    and c.denominator == 1):
                raise Outside(f"the angle of {func} must be an integer combination of inputs "
                              "(such as x, x + y or 2*x - y)")
            combo[m[0][0]] = int(c)
        order = {n: i for i, n in enumerate(self.inputs)}
        terms = sorted(combo.items(), key=lambda t: order[t[0]])
        if not terms:
            return self.const(0 if func == "sin" else 1)
        sign = 1
        if terms[0][1] < 0:
            terms = [(n, -k) for n, k in terms]
            sign = -1 if func == "sin" else 1
        g = self.graph
        if len(terms) == 1 and terms[0][1] == 1:
            arg = text = terms[0][0]
        else:
            arg = text = combination_text(terms)
            if arg not in g:
                g.add_formula(arg, [Addend(k, [(n, 1)]) for n, k in terms])
        code = f"{func}({text})"
        if code not in g:
            g.add_trig(Func(func), arg, code)
        return {((code, 1),): Fraction(sign)}

    # ---------------------------------------------------------------- the graph
    def _atom(self, lin: Lin) -> tuple[str, int]:
        """The variable of a sum of several terms and its sign: the sum is S = sign·(the
        variable), its first term positive (in an order of the terms that does not depend on the
        names the sums got); equal small sums are one variable."""
        digest = self._digest
        first = min(lin, key=lambda m: tuple((digest.get(c, c), e) for c, e in m))
        sign = -1 if lin[first] < 0 else 1
        if sign < 0:
            lin = {m: -v for m, v in lin.items()}
        key = frozenset(lin.items()) if len(lin) <= MEMO_TERMS else None
        if key is not None and key in self._atoms:
            return self._atoms[key], sign
        owner = self.owner or "expr"
        self._serial[owner] = self._serial.get(owner, 0) + 1
        code = f"{owner}.{self._serial[owner]}"
        self.graph.add_formula(code, self._addends(lin))
        self._sums[code] = owner
        terms = sorted(repr((tuple((digest.get(c, c), e) for c, e in m), v)) for m, v in lin.items())
        digest[code] = hashlib.blake2b("\n".join(terms).encode(), digest_size=16).hexdigest()
        if key is not None:
            self._atoms[key] = code
        return code, sign

    def _square(self, base: str, j: int) -> str:
        """The variable base^(2^j), j ≥ 1, made from the one of 2^(j-1) by a square."""
        code = f"{base}^{2 ** j}"
        if code not in self.graph:
            below = base if j == 1 else self._square(base, j - 1)
            self.graph.add_formula(code, [Addend(1, [(below, 2)])])
        return code

    def _power_factors(self, code: str, e: int) -> list[tuple[str, int]]:
        """X^e as factors with exponents 1 or 2, by repeated squaring: X, X², or the squares
        X^(2^j) for the binary digits j of e (and X for the last one)."""
        if e <= 2:
            return [(code, e)]
        if e & (e - 1) == 0:  # 2^j: (X^(2^(j-1)))²
            return [(self._square(code, e.bit_length() - 2), 2)]
        out = [(code, 1)] if e & 1 else []
        out += [(self._square(code, j), 1) for j in range(1, e.bit_length()) if e >> j & 1]
        return out

    def _addends(self, lin: Lin) -> list[Addend]:
        out = []
        for m, c in lin.items():
            factors: list[tuple[str, int]] = []
            for code, e in m:
                factors += self._power_factors(code, e)
            out.append(Addend(c, factors))
        self._tick(len(out))
        return ordered(out)

    def finish(self, outputs: Iterable[tuple[str, object]]) -> CalculatingGraph:
        """The starting calculating graph with ``outputs`` (name, where each is listed), checked:
        every output is a defined expression, listed once, and no expression uses itself."""
        g = self.graph
        seen: set[str] = set()
        for name, where in outputs:
            kind = self.kind.get(name)
            if kind is None:
                raise Outside(f"unknown output '{name}' (not a declared expression)", where)
            if kind != "expression":
                raise Outside(f"'{name}' is {self._article(kind)}; an output is a named expression "
                              f"(write out_{name} = {name})", where)
            if name in seen:
                raise Outside(f"'{name}' is listed as an output twice", where)
            seen.add(name)
            g.outputs.append(name)
        if not g.outputs:
            raise Outside("no outputs: list them with an output line (output f, g)")
        for name, where in self.pending.items():
            raise Outside(f"unknown name '{name}' (not a declared input or parameter, nor a defined "
                          "expression)", where, self._user(name))
        self._check_cycles()
        g = self.graph = self._canonical(g)
        g.prune()
        g.meta.update({"form": FORM, "mechanism": g.name, "dof": len(self.inputs),
                       "inputs": list(self.inputs), "input_array": INPUT_ARRAY,
                       "arrays": {OUTPUT_ARRAY: {"shape": [len(g.outputs)], "entries": list(g.outputs)}}})
        if self.symbols:
            g.meta["theta"] = list(self.symbols)
        g.relevel()
        g.verify()
        return g

    def _canonical(self, g: CalculatingGraph) -> CalculatingGraph:
        """The graph with the sums of each named expression numbered in an order of their own
        (by a digest of what each sum is), not in the order a reader met them: a file and SymPy,
        which order the terms of a sum differently, give one graph."""
        digest = self._digest
        by_owner: dict[str, list[str]] = {}
        for code, owner in self._sums.items():
            by_owner.setdefault(owner, []).append(code)
        rename = {}
        for owner, codes in by_owner.items():
            for k, code in enumerate(sorted(codes, key=lambda c: (digest[c], c)), start=1):
                rename[code] = f"{owner}.{k}"
        if all(k == v for k, v in rename.items()):
            return g
        for code in list(g):  # the squares of a sum: X^4 of f.2 is f.2^4
            base, sep, power = code.rpartition("^")
            if sep and base in rename:
                rename[code] = f"{rename[base]}^{power}"
        return renamed(g, rename)

    def _user(self, name: str) -> str | None:
        """The first expression that uses ``name``."""
        return next((e for e, used in self.refs.items() if name in used), None)

    def _check_cycles(self) -> None:
        """Refuse an expression that uses itself, directly or through others, naming the loop."""
        state: dict[str, int] = {}  # 1 on the path, 2 done
        for start in self.refs:
            if start in state:
                continue
            path: list[str] = [start]
            stack = [iter(self.refs[start])]
            state[start] = 1
            while stack:
                nxt = next(stack[-1], None)
                if nxt is None:
                    state[path.pop()] = 2
                    stack.pop()
                    continue
                if state.get(nxt) == 1:
                    loop = path[path.index(nxt):] + [nxt]
                    raise Outside(f"'{nxt}' uses itself ({' -> '.join(loop)})", self.refs[path[-1]][nxt],
                                  path[-1])
                if nxt not in state:
                    state[nxt] = 1
                    path.append(nxt)
                    stack.append(iter(self.refs[nxt]))


def ordered(addends: list[Addend]) -> list[Addend]:
    """The addends of a formula in one order: by their factors, then their coefficients."""
    return sorted(addends, key=lambda a: (a.factors, a.coef))


def renamed(g: CalculatingGraph, rename: dict[str, str]) -> CalculatingGraph:
    """A copy of the starting graph ``g`` with the variables of ``rename`` under new codes."""
    new = CalculatingGraph(g.name)
    g.relevel()

    def r(code: str) -> str:
        return rename.get(code, code)

    for code in g.in_level_order():
        var = g[code]
        if var.type == VarType.CONSTANT:
            new.add_constant(r(code), var.value)  # type: ignore[arg-type]
        elif var.type == VarType.PARAMETER:
            new.add_parameter(r(code), var.value)
        elif var.is_input:
            new.add_input(r(code), var.func, var.index)  # type: ignore[arg-type]
        elif var.is_trig:
            new.add_trig(var.func, r(var.arg), r(code))  # type: ignore[arg-type]
        else:
            new.add_formula(r(code), ordered([Addend(a.coef, [(r(f), e) for f, e in a.factors])
                                              for a in var.formula]))
    new.outputs = [r(c) for c in g.outputs]
    new.meta = dict(g.meta)
    return new
