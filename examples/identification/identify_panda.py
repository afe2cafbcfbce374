"""Identify the Panda's base inertial parameters from simulated, noisy joint torques.

    python examples/identification/identify_panda.py [--noise 0.5] [--samples 2000] [--plot docs/identification_panda.png]

1. calcgraph emits the Panda's base regressor as NumPy code (``calcgraph emit ... --form regressor
   --target numpy``): ``base_regressor(Q, Qd, Qdd)`` gives Yb (N, 7, b) for N states at once.
2. The base parameters' true values θ_b = K θ come from the URDF's masses and inertias and the
   combinations of ``calcgraph base-params`` (grouping rules, checked numerically).
3. "Measured" torques along an excitation trajectory (five harmonics per joint) are Pinocchio's
   ``rnea`` on its own model of the URDF, plus Gaussian noise of ``--noise`` N·m.
4. θ_b is estimated by least squares, τ = Yb θ_b stacked over the trajectory, and compared with the
   truth; the estimate then predicts the torques of another trajectory.

Prints a table of the estimates against the truth; ``--plot`` draws them (needs matplotlib).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
URDF = ROOT / "tests" / "fixtures" / "panda_arm.urdf"


def emitted_base_regressor(mech, directory: Path):
    """The NumPy module that calcgraph emits for the Panda's regressor form, imported."""
    from calcgraph.api import build
    from calcgraph.emit import emit_files

    graph = build(mech, form="regressor").graph
    (name, text), = emit_files(graph, ["numpy"]).items()
    path = directory / name
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def trajectory(n: int, samples: int, seed: int, period: float = 10.0, harmonics: int = 5):
    """q, q̇, q̈ of a finite Fourier series per joint (the usual excitation trajectory), sampled
    uniformly over one period."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, period, samples, endpoint=False)
    w = 2 * np.pi / period
    a = rng.normal(0, 0.5, (harmonics, n)) / np.arange(1, harmonics + 1)[:, None]
    b = rng.normal(0, 0.5, (harmonics, n)) / np.arange(1, harmonics + 1)[:, None]
    q0 = rng.uniform(-1, 1, n)
    Q, V, A = np.tile(q0, (samples, 1)), np.zeros((samples, n)), np.zeros((samples, n))
    for k in range(1, harmonics + 1):
        s, c = np.sin(k * w * t)[:, None], np.cos(k * w * t)[:, None]
        Q += (a[k - 1] * s + b[k - 1] * c) / (k * w)
        V += a[k - 1] * c - b[k - 1] * s
        A += -k * w * (a[k - 1] * s + b[k - 1] * c)
    return Q, V, A


def measured_torques(Q, V, A, noise: float, seed: int):
    """Pinocchio's rnea on its own model of the URDF, plus Gaussian noise (N·m)."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    tau = np.array([pin.rnea(model, data, q, v, a) for q, v, a in zip(Q, V, A)])
    return tau + np.random.default_rng(seed).normal(0, noise, tau.shape)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--noise", type=float, default=0.5, help="standard deviation of the torque noise, N·m")
    p.add_argument("--samples", type=int, default=2000, help="states along the excitation trajectory")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--plot", type=Path, help="draw the estimates against the truth into this PNG")
    args = p.parse_args(argv)

    from calcgraph.compiler.standard import standard_parameters
    from calcgraph.compiler.identification import grouping_rules
    from calcgraph.compiler.loading import load_mechanism

    mech = load_mechanism(URDF)
    base = grouping_rules(mech)
    truth = np.array([float(x) for x in base.values(standard_parameters(mech))])
    with tempfile.TemporaryDirectory() as tmp:
        code = emitted_base_regressor(mech, Path(tmp))
        Q, V, A = trajectory(mech.n, args.samples, args.seed)
        tau = measured_torques(Q, V, A, args.noise, args.seed + 1)
        Yb = code.base_regressor(Q, V, A)  # (N, n, b)
        W = Yb.reshape(-1, base.count)
        estimate, *_ = np.linalg.lstsq(W, tau.ravel(), rcond=None)
        residual = tau.ravel() - W @ estimate
        variance = residual @ residual / max(1, W.shape[0] - W.shape[1])
        sigma = np.sqrt(variance * np.diag(np.linalg.inv(W.T @ W)))  # the estimate's standard deviation
        # validation: another trajectory, torques without noise
        Qv, Vv, Av = trajectory(mech.n, 500, args.seed + 10)
        tau_v = measured_torques(Qv, Vv, Av, 0.0, 0)
        predicted = code.base_regressor(Qv, Vv, Av) @ estimate
    names = base.names()
    sv = np.linalg.svd(W / np.linalg.norm(W, axis=0), compute_uv=False)
    print(f"Panda: {mech.n} joints, {len(base.standard)} standard parameters, {base.count} base parameters; "
          f"{args.samples} states, noise σ = {args.noise} N·m")
    print(f"condition number of the stacked base regressor (columns scaled): {sv[0] / sv[-1]:.3g}; "
          f"residual RMS {np.sqrt(np.mean(residual ** 2)):.3f} N·m")
    print(f"validation trajectory: torque prediction error RMS {np.sqrt(np.mean((predicted - tau_v) ** 2)):.3f} N·m "
          f"(torques RMS {np.sqrt(np.mean(tau_v ** 2)):.2f} N·m)")
    inside = int(np.sum(np.abs(estimate - truth) <= 2 * sigma))
    print(f"{inside} of {base.count} estimates within two standard deviations (σ̂²(WᵀW)⁻¹) of the truth")
    print(f"{'base parameter':<10} {'truth':>12} {'estimate':>12} {'error':>10} {'2σ':>9}")
    for name, t, e, s in zip(names, truth, estimate, sigma):
        print(f"{name:<10} {t:>12.5g} {e:>12.5g} {e - t:>10.2g} {2 * s:>9.2g}")
    if args.plot is not None:
        plot(args.plot, names, truth, estimate, sigma, tau_v, predicted, args)
    return 0


def plot(path: Path, names, truth, estimate, sigma, tau_v, predicted, args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(2, 1, figsize=(11, 7.5), gridspec_kw={"height_ratios": [3, 2]})
    x = np.arange(len(names))
    ax.bar(x - 0.2, truth, 0.4, label="truth (URDF)", color="#4c72b0")
    ax.bar(x + 0.2, estimate, 0.4, yerr=2 * sigma, error_kw={"lw": 0.8, "capsize": 1.5},
           label="least-squares estimate ± 2σ", color="#dd8452")
    ax.set_xticks(x, names, rotation=90, fontsize=7)
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.set_ylabel("value (SI, symlog)")
    ax.set_title(f"Panda: the {len(names)} base parameters from {args.samples} noisy torque samples "
                 f"(σ = {args.noise} N·m) through the emitted NumPy base regressor")
    ax.legend(fontsize=8)
    t = np.arange(len(tau_v))
    for j in range(tau_v.shape[1]):
        line, = bx.plot(t, tau_v[:, j], lw=1.2, label=f"joint {j + 1}")
        bx.plot(t, predicted[:, j], "--", lw=1.0, color=line.get_color())
    bx.set_xlabel("state along a validation trajectory")
    bx.set_ylabel("τ (N·m)")
    bx.set_title("validation: Pinocchio's rnea (solid) and Yb θ̂_b (dashed)", fontsize=9)
    bx.legend(fontsize=7, ncol=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
