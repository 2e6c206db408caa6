"""The symbolic closed loop is the loop the simulator integrates, for each method's own law."""

import numpy as np
import pytest
import sympy

from ubf_verify.case import load_case
from ubf_verify.control_law import control_terms
from ubf_verify.kinematics import rotation
from ubf_verify.loop_symbolic import (
    BETA,
    H1,
    HBAR,
    KL,
    KLD,
    KU,
    KUD,
    REGIONS,
    W,
    Z,
    axis_loop,
    closed_loop,
)  # fmt: skip
from ubf_verify.methods.registry import load_method

PAPER = load_case("paper")

NO_HBAR_TBF = """name = "tbf_nohbar"
label = "traditional, no Hbar1"
[barrier]
name = "traditional"
V = "log(1/(1 - E**2))/2"
[law]
n = "zero"
hbar1 = false
observer = false
"""


@pytest.fixture(scope="module")
def tbf_nohbar(tmp_path_factory):
    path = tmp_path_factory.mktemp("m") / "tbf_nohbar.toml"
    path.write_text(NO_HBAR_TBF)
    return str(path)


@pytest.mark.parametrize("method", ["pbf", "tbf", "quadratic", "tangent", "FILE"])
def test_z1_dot_equals_the_implemented_law(method, tbf_nohbar):
    """z1_dot of the symbolic loop at random states equals R nu - eta_d_dot of control_terms.

    ``w = (R z2)_i`` is taken from the numeric ``z2``; both bounds' jets give ``Hbar1``.
    """
    method = tbf_nohbar if method == "FILE" else method
    m = load_method(method)
    g = PAPER.gains
    rng = np.random.default_rng(5)
    loop = closed_loop(m)
    args = (Z, W, H1, BETA, KL, KU, KLD, KUD)
    fns = {s: sympy.lambdify(args, ax.with_hbar1(ax.z1_dot), modules="mpmath")
           for s, ax in loop.axes.items()}  # fmt: skip
    for t in (3.1, 47.0, 90.5):
        ref, lo, up = PAPER.reference.jet(t), PAPER.lower.jet(t), PAPER.upper.jet(t)
        E = rng.uniform(-0.95, 0.95, (20, 3))
        eta = ref[0] + np.where(E > 0, E * up[0], E * lo[0])
        nu = rng.normal(size=(20, 3))
        terms = control_terms(m, PAPER.vessel, eta, nu, np.zeros((20, 3)), ref, lo, up,
                              g.H1, g.H2, g.beta)  # fmt: skip
        w = np.einsum("...ij,...j->...i", rotation(eta[:, 2]), terms.z2)
        for j in range(20):
            for i in range(3):
                side = "u" if terms.z1[j, i] > 0 else "l"
                value = float(fns[side](terms.z1[j, i], w[j, i], g.H1[i], g.beta, lo[0, i],
                                        up[0, i], lo[1, i], up[1, i]))  # fmt: skip
                assert value == pytest.approx(terms.z1_dot[j, i], rel=1e-9, abs=1e-9)


def test_the_law_choices_appear_in_the_model(tbf_nohbar):
    pbf, tbf, bare = closed_loop("pbf"), closed_loop("tbf"), closed_loop(tbf_nohbar)
    for side in REGIONS:
        assert pbf.axes[side].z1_dot.has(HBAR) and pbf.axes[side].n != 0
        assert tbf.axes[side].z1_dot.has(HBAR) and tbf.axes[side].n == 0
        assert not bare.axes[side].z1_dot.has(HBAR) and bare.axes[side].Hbar1 == 0
    assert sympy.simplify(bare.axes["u"].z1_dot - (W - H1 * Z)) == 0
    assert closed_loop("tbf-obs").observer and not closed_loop("tbf").observer
    assert axis_loop("pbf", "l").k == KL
    with pytest.raises(ValueError, match="side"):
        axis_loop("pbf", "x")
