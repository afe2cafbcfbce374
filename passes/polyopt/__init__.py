"""The polynomial-set optimiser behind ``products``, ``monomials`` and ``factor``.

Input: a :class:`~.system.System` of output polynomials with exact rational coefficients over a
few variables. Output: a straight-line program (a list of :class:`~.system.Assignment`)

    target = Σ_i coef_i · Π_j factor_ij ^ e_ij        (e_ij in {1, 2})

where every factor is an input or an earlier target, computing every output with few operations
under the paper's counting rule (:func:`calcgraph.compiler.counting.term_mults`).

One module per algorithm:

* :mod:`.system`: the System, its cost, and :func:`dedupe_outputs` (outputs equal up to a constant
  factor computed once);
* :mod:`.fast_extract`: FX-style greedy extraction with exact gains (double-cube divisors,
  two-literal cubes with squares, coefficient cubes), beyond the paper;
* :mod:`.paper`: the paper's literal algorithms, monomial extraction (eqs. (14)-(15)) and
  division into products (eq. (16));
* :mod:`.cleanup`: alias removal and cost-neutral inlining, ``2·P → P + P``, and the score of a
  program (:func:`~.cleanup.scored_program`) by which the search and the driver compare systems;
* :mod:`.search`: the pilot method and large-neighbourhood search around the greedy result;
* :mod:`.split`: Horner splitting of expressions too large for the extraction's pair table;
* :mod:`.driver`: :func:`optimize_system`, a method with an effort preset, within the budget.
"""

from .cleanup import cleanup, split_doubles
from .driver import BIASES, METHODS, PRESETS, optimize_system
from .fast_extract import fast_extract
from .paper import divide_products, extract_monomials
from .search import pilot_extract, polish
from .split import split_large
from .system import Assignment, System, cost, dedupe_outputs

__all__ = ["Assignment", "System", "cost", "dedupe_outputs", "fast_extract", "divide_products",
           "extract_monomials", "cleanup", "split_doubles", "pilot_extract", "polish",
           "optimize_system", "split_large", "METHODS", "PRESETS", "BIASES"]
