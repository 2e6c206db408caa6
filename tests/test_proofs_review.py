"""Broken designs fed to the proven/certified verdicts must not survive them (issue 18 review).

Each test feeds a design that is wrong in one way (a barrier that grows without bound as
k -> inf, a candidate negative on a sliver the certificate could skip, ...) and asserts the
verdict is not ``proven``/``certified``, with no exception escaping the check.
"""

from __future__ import annotations

import pytest

from ubf_verify.checks import remark2

CANDIDATE = """name = "{name}"
[barrier]
V = "{V}"
[law]
n = "{n}"
hbar1 = true
observer = true
"""


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    root = tmp_path_factory.mktemp("review")

    def write(name: str, V: str, n: str = "zero") -> str:
        path = root / f"{name}.toml"
        path.write_text(CANDIDATE.format(name=name, V=V, n=n))
        return str(path)

    return write


def test_remark2_fails_a_barrier_that_grows_with_k_instead_of_raising(design):
    # V = k^4 L/2 ~ k^2 z^2/2 -> inf as k -> inf: the float kernel refuses k = inf, and the
    # claim must fail with that limit, not end in a traceback
    r = remark2.check(barrier=design("p4", "(k**4/2)*log(1/(1 - E**2))"))
    assert r.verdict == "failed"
    assert r.evidence["exact_limit_k_to_inf"] == "oo"
    kernel = r.evidence["float_implementation_at_k_inf"]
    assert kernel["V(z, inf)"] is None and "grows without bound" in kernel["refused"]
    assert "k -> inf is oo" in r.evidence["finding"]
