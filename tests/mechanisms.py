"""Random mechanisms with exact parameters, for cross-checks against Pinocchio (they live in the
package, :mod:`calcgraph.compiler.random_mechanisms`, so that a study can name them too)."""

from calcgraph.compiler.random_mechanisms import (full_inertia, random_mechanism, rational,  # noqa: F401
                                                  unit_vector, vector)


def random_arm(seed: int, n: int, *, parallel: float = 0.5, name: str | None = None):
    """A serial arm of ``n`` revolute joints whose axes are coordinate axes of the base frame, each
    parallel to the one before with the chance ``parallel`` and otherwise turned a quarter turn
    from it (the pattern of industrial arms: the paper robot, the UR5, the z1), with random
    vectors, masses and full inertia tensors: a robot like those the guards of ``scale`` and
    ``auto`` were measured on, but not one of them."""
    import random as _random
    from fractions import Fraction

    from calcgraph.compiler.mechanism import mechanism_from_dict

    rng = _random.Random(seed)
    axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    axis, joints = 2, []
    for i in range(n):
        if i and rng.random() >= parallel:
            axis = rng.choice([k for k in range(3) if k != axis])
        joints.append({"name": f"j{i}", "type": "revolute", "parent": "base" if i == 0 else f"j{i - 1}",
                       "axis": [Fraction(x) for x in axes[axis]], "from_parent": vector(rng),
                       "to_joint": vector(rng), "mass": rational(rng, 0.2, 6), "inertia": full_inertia(rng)})
    return mechanism_from_dict({"name": name or f"random-arm-{seed}-{n}", "gravity": [0, 0, Fraction("-9.81")],
                                "joint": joints}, f"<random arm {seed}>")
