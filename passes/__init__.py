"""The reduction passes (section 2.2.2), one module per pass.

``PASSES`` lists them; the package's entry point (group ``calcgraph.passes``) names this tuple, so
:data:`calcgraph.compiler.pipeline.REGISTRY` knows every pass without importing this package by
name.
"""

from .cse import Cse
from .expand import Expand
from .factor import Factor
from .hoist import Hoist
from .monomials import Monomials
from .products import Products
from .select import Select
from .substitute import Substitute
from .trig import Trig
from .zero_one import ZeroOne

PASSES = (ZeroOne, Select, Expand, Trig, Cse, Products, Monomials, Factor, Substitute, Hoist)

__all__ = ["PASSES", *(cls.__name__ for cls in PASSES)]
