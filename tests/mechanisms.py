"""Random mechanisms with exact parameters, for cross-checks against Pinocchio (they live in the
package, :mod:`calcgraph.compiler.random_mechanisms`, so that a study can name them too)."""

from calcgraph.compiler.random_mechanisms import (full_inertia, random_mechanism, rational,  # noqa: F401
                                                  unit_vector, vector)
