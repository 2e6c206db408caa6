"""``ubf_verify.testing`` and its pytest plugin, as a user's project sees them."""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import settings

from ubf_verify import testing
from ubf_verify.testing import assert_barrier, assert_claims, assert_invariant

ROOT = Path(__file__).resolve().parents[1]

USER_TEST = """\
from hypothesis import given, settings
from hypothesis import strategies as st
from ubf_verify.testing import assert_barrier

def test_universal_barrier():
    assert_barrier("universal")

def test_traditional_barrier():
    assert_barrier("traditional")

@given(st.integers())
def test_profile_is_the_plugins(i):
    assert settings().max_examples == 2000
"""


def _installed_metadata(site: Path) -> None:
    """A dist-info with the entry points of pyproject.toml, as ``pip install`` leaves it.

    importlib.metadata finds it on sys.path, so pytest loads the plugin through the very
    entry point the package declares.
    """
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    info = site / f"ubf_verify-{project['version']}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: ubf-verify\nVersion: {project['version']}\n"
    )
    lines = []
    for group, entries in project["entry-points"].items():
        lines.append(f"[{group}]")
        lines += [f"{name} = {target}" for name, target in entries.items()]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n")


def test_a_user_project_passes_for_universal_and_fails_readably_for_traditional(tmp_path):
    site, project = tmp_path / "site", tmp_path / "project"
    _installed_metadata(site)
    project.mkdir()
    (project / "test_my_barrier.py").write_text(USER_TEST)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(site)])}
    env.pop("PYTEST_ADDOPTS", None)
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
         "--hypothesis-profile=ubf-thorough", "test_my_barrier.py"],
        cwd=project, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out  # one test fails: the traditional barrier
    assert "1 failed, 2 passed" in out, out
    assert "FAILED test_my_barrier.py::test_traditional_barrier" in out
    assert "AssertionError: barrier 'traditional': 2 of 4 claim(s) not as expected" in out
    assert "remark2 (Remark 2) failed: The barrier tends to z^2/2 as k -> inf" in out
    assert "Counterexample:" in out
    # test_profile_is_the_plugins passed: the profile came through the entry point. Without
    # the installed metadata the same option is an error (only checkable where this interpreter
    # does not have the package installed already, as in a source checkout; an installed
    # package, as in CI, registers the plugin itself):
    installed = any(
        ep.value.startswith("ubf_verify")
        for ep in importlib.metadata.entry_points(group="pytest11")
    )
    if installed:
        return
    env["PYTHONPATH"] = str(ROOT / "src")
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
         "--hypothesis-profile=ubf-thorough", "-k", "profile", "test_my_barrier.py"],
        cwd=project, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode != 0 and "ubf-thorough" in proc.stdout + proc.stderr


def test_profiles_are_registered_under_their_names():
    testing.register_profiles()
    assert settings.get_profile("ubf-ci").max_examples == 40
    assert settings.get_profile("ubf-ci").deadline is None
    assert settings.get_profile("ubf-thorough").max_examples == 2000


def test_assert_barrier_returns_the_results_and_names_failures():
    results = assert_barrier("universal", claims=["thm1-9", "remark3"], examples=40)
    assert [r.claim_id for r in results] == ["thm1-9", "remark3"]
    with pytest.raises(AssertionError, match=r"thm1-9 \(Theorem 1 \(9\)\) failed") as info:
        assert_barrier("traditional", claims=["thm1-9"], examples=40)
    assert "Counterexample: {\"lower\"" in str(info.value)


def test_assert_barrier_takes_a_model_function():
    def log_barrier(E, k, ctx):  # the universal barrier, Eq. (8), written by a user
        return k * k / 2 * ctx.log(1 / (1 - E * E))

    assert [r.claim_id for r in assert_barrier(log_barrier, examples=40)] == ["remark2", "thm1-9"]

    def scaled(E, k, ctx):  # not universal: tends to 2 z^2/2
        return 2 * log_barrier(E, k, ctx)

    with pytest.raises(AssertionError, match="(?s)barrier 'scaled'.*remark2"):
        assert_barrier(scaled, examples=40)
    with pytest.raises(ValueError, match="remark3 do not apply"):
        assert_barrier(scaled, claims=["remark3"])


def test_assert_invariant_passes_for_pbf_and_names_the_crossing_of_quadratic():
    assert_invariant("paper", "pbf", examples=2, t_final=10)
    with pytest.raises(AssertionError, match=r"crossed the bound on axis \w+ at t = [\d.]+ s"):
        assert_invariant("paper", "quadratic", examples=1, observer=False, t_final=70)


def test_assert_claims_against_an_expectation():
    assert_claims("paper", "pbf", expect={"eq15": "failed"}, claims="eq15")
    with pytest.raises(AssertionError, match="eq15: expected not failed .*got failed"):
        assert_claims("paper", "pbf", claims="eq15")
    with pytest.raises(AssertionError, match="eq15: expected proven, got failed"):
        assert_claims("paper", "pbf", expect={"eq15": "proven"}, claims="eq15")
