"""Generated modules: cached by content, compiled by numba, equal to sympy's own evaluation."""

from __future__ import annotations

import math

import numpy as np
import sympy

from ubf_verify.ode import codegen

t = sympy.Symbol("t", real=True)


def test_generated_expressions_compile_and_match_lambdify(tmp_path, monkeypatch):
    monkeypatch.setenv("UBF_VERIFY_CACHE", str(tmp_path))
    exprs = [
        sympy.sin(t / 50) * 60 + sympy.Rational(6, 5),
        sympy.diff(sympy.sqrt(1 + t**2) * sympy.exp(-t / 10), t, 2),
        sympy.Abs(sympy.cos(3 * t)) + sympy.atan(t),
        sympy.oo,
        sympy.Integer(0),
    ]
    src = "import math\nimport numba\n\n" + codegen.expressions_function_source(
        "f", t, exprs, "@numba.njit(cache=True)"
    )
    module = codegen.load_generated(src, "test_exprs")
    assert module is codegen.load_generated(src, "test_exprs")
    ref = sympy.lambdify(t, exprs, modules="math")
    for tv in np.linspace(0.0, 30.0, 61):
        got = module.f(float(tv))
        want = ref(float(tv))
        assert len(got) == len(exprs)
        for a, b in zip(got, want, strict=True):
            assert a == b or math.isclose(a, b, rel_tol=1e-14, abs_tol=1e-300)
    assert module.f(1.0)[3] == math.inf
    files = list((tmp_path / "kernels").glob("test_exprs_*.py"))
    assert len(files) == 1 and files[0].read_text() == src


def test_dependencies_change_the_module(tmp_path, monkeypatch):
    monkeypatch.setenv("UBF_VERIFY_CACHE", str(tmp_path))
    src = "VALUE = 1\n"
    a = codegen.load_generated(src, "dep", depends=["one"])
    b = codegen.load_generated(src, "dep", depends=["two"])
    assert a is not b and a.__file__ != b.__file__
    assert len(list((tmp_path / "kernels").glob("dep_*.py"))) == 2


def test_unwritable_cache_falls_back_to_a_temporary_folder(tmp_path, monkeypatch):
    blocked = tmp_path / "file"
    blocked.write_text("")
    monkeypatch.setenv("UBF_VERIFY_CACHE", str(blocked))
    path = codegen.kernels_dir()
    assert path.is_dir() and blocked not in path.parents
