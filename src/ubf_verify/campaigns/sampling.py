"""Points of the uncertainty set and the case each one describes.

A point is a vector ``u`` in the unit cube, one coordinate per
:class:`~ubf_verify.campaigns.spec.Dimension`; :func:`member_case` turns it into a
complete, validated :class:`~ubf_verify.case.Case`, so every member can be written out
as a case file and simulated again by ``ubf-verify simulate``.

What the set contains:

``disturbance.family = "scale"``
    ``d(t) = s d_case(t)`` with ``s`` in ``scale = [lo, hi]``: the case's disturbance,
    larger or smaller (the case key ``disturbance.scale``). If the case's ``d`` meets
    Assumption 1 with ``U``, ``U_dot``, the member's meets it with ``s U``, ``s U_dot``.
``disturbance.family = "sinusoids"``
    Per axis ``i``, with ``m = components``::

        d_i(t) = c_i + sum_j a_ij sin(w_ij t + phi_ij)
        c_i = U_i/(m+1) (2 g_i - 1),  a_ij = U_i/(m+1) alpha_ij,
        w_ij = U_dot_i/U_i (m+1)/m omega_ij,     g, alpha, omega in [0, 1], phi in [0, 2 pi]

    so ``|d_i| <= U_i`` and ``|d_dot_i| <= sum_j a_ij w_ij <= U_dot_i`` for every ``t``
    (Assumption 1), whatever the point.
``initial = "inside"``
    ``E_i(0)`` in ``(-margin, margin)``; ``z1 = k E`` with ``k`` the bound selected by the
    sign of ``E`` (Eqs. (5)-(7)), ``eta0 = eta_d(0) + z1`` (as
    :func:`ubf_verify.simulation.initial_states_inside`), so ``|E_i(0)| < 1`` by construction.
    On an axis without a bound ``z1 = (1, 1, 0.1) E`` [m, m, rad].
``gains``
    ``H1``, ``H2``, ``kappa1`` of the case times a factor in ``[lo, hi]``.
``plant``
    The case's ``[plant]``: every coefficient ``c`` of the controller's model named in the
    set becomes ``c (1 + e_c)`` (:func:`ubf_verify.case.uncertainty.relative_vessel`); the
    law and the observer keep the model.
``noise``
    The case's ``[noise]``: RMS ``level * (eta, nu)`` with the realisation of seed
    ``floor(noise_seed)``, a coordinate of the point like any other.
``actuator``
    The case's ``[actuator]``: ``tau_max * scale``.

Randomness: member ``i`` of phase ``p`` draws from
``numpy.random.SeedSequence(seed, spawn_key=(p, i))``, so a member's point depends on
the campaign seed and its index only, never on the order or place it runs in.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..case import Case, Gains
from ..case.fields import DISTURBANCE_AXES
from ..case.uncertainty import Actuator, MeasurementNoise, relative_vessel
from ..signals import ScalarSignal, VectorSignal
from .spec import NOISE_SEEDS, Dimension, Uncertainty

__all__ = ["PHASES", "member_rng", "random_points", "member_case", "point_values"]

#: Phases of a campaign and their spawn-key prefix.
PHASES: dict[str, int] = {"montecarlo": 0, "random": 1, "optimizer": 2}

_FREE_SCALE = (1.0, 1.0, 0.1)  # [m, m, rad], z1 per unit E on an axis without a bound


def member_rng(seed: int, phase: str, index: int) -> np.random.Generator:
    """The generator of member ``index`` of ``phase``: ``SeedSequence(seed, (phase, index))``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(PHASES[phase], index)))


def random_points(seed: int, phase: str, indices: Sequence[int], n_dims: int) -> NDArray:
    """Independent uniform points of the unit cube, one per member index, shape (n, n_dims)."""
    return np.array([member_rng(seed, phase, int(i)).random(n_dims) for i in indices], float)


def point_values(dims: Sequence[Dimension], u: NDArray) -> dict[str, float]:
    """``{dimension name: value}`` of the unit point ``u``."""
    return {d.name: d.value(x) for d, x in zip(dims, np.asarray(u, float), strict=True)}


def _num(x: float) -> str:
    return repr(float(x))


def _sinusoid_texts(unc: Uncertainty, values: dict[str, float]) -> list[str]:
    m = unc.components
    texts = []
    for i, axis in enumerate(DISTURBANCE_AXES):  # d_u, d_v, d_r: the body frame
        U, U_dot = unc.U[i], unc.U_dot[i]
        share = U / (m + 1)
        terms = [_num(share * values[f"d_{axis}_offset"])]
        for j in range(1, m + 1):
            a = share * values[f"d_{axis}_amp{j}"]
            w = U_dot / U * (m + 1) / m * values[f"d_{axis}_freq{j}"]
            phi = values[f"d_{axis}_phase{j}"]
            terms.append(f"{_num(a)}*sin({_num(w)}*t + {_num(phi)})")
        texts.append(" + ".join(terms))
    return texts


def _eta0_inside(case: Case, E: NDArray) -> NDArray:
    lower, upper = case.lower.value(0.0), case.upper.value(0.0)
    k = np.where(E > 0.0, upper, lower)
    k = np.where(np.isfinite(k), k, np.asarray(_FREE_SCALE))
    return case.reference.value(0.0) + k * E


def member_case(base: Case, unc: Uncertainty, u: NDArray, name: str) -> Case:
    """The case of the unit point ``u`` (validated like any case).

    Parameters
    ----------
    base : Case
        The campaign's nominal case.
    unc : Uncertainty
        The set.
    u : ndarray, shape (n_dims,)
        Unit-cube coordinates, in the order of ``unc.dimensions()``.
    name : str
        Name of the new case.
    """
    values = point_values(unc.dimensions(), u)
    changes: dict = {"name": name, "source": f"{base.source}#{name}"}
    if unc.family == "scale":
        # the case's own signals with a factor: members share one compiled loop
        changes["disturbance_scale"] = values["disturbance_scale"] * base.disturbance_scale
    elif unc.family == "sinusoids":
        texts = _sinusoid_texts(unc, values)
        changes["disturbance"] = VectorSignal([ScalarSignal.from_text(t) for t in texts])
    if unc.initial == "inside":
        E = np.array([values[f"E0_{a}"] for a in ("x", "y", "psi")])
        changes["eta0"] = _eta0_inside(base, E)
    if unc.gains:
        g = base.gains
        f = {k: values.get(f"gain_{k}", 1.0) for k in ("H1", "H2", "kappa1")}
        changes["gains"] = Gains(
            H1=g.H1 * f["H1"], H2=g.H2 * f["H2"], kappa1=g.kappa1 * f["kappa1"], beta=g.beta
        )
    if unc.plant:
        errors = {name: values[f"plant_{name}"] for name in unc.plant}
        changes["plant"] = relative_vessel(base.vessel, errors, changes["source"], "plant")
    if unc.noise_eta is not None:
        level = values.get("noise_level", 1.0)
        changes["noise"] = MeasurementNoise(
            eta_std=level * np.asarray(unc.noise_eta), nu_std=level * np.asarray(unc.noise_nu),
            bandwidth=unc.noise_bandwidth, components=unc.noise_components,
            seed=min(int(values["noise_seed"]), NOISE_SEEDS - 1), source=changes["source"],
        )  # fmt: skip
    if unc.tau_max is not None:
        scale = values.get("tau_max_scale", 1.0)
        changes["actuator"] = Actuator(
            tau_max=scale * np.asarray(unc.tau_max), source=changes["source"]
        )
    return base.replace(**changes)
