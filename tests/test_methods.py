"""Method files and the method registry, end to end from the command line."""

from __future__ import annotations

import json
import tomllib
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from ubf_verify.cli import app
from ubf_verify.errors import UserInputError
from ubf_verify.methods.definition import BarrierDefinitionError, define_barrier
from ubf_verify.methods.files import (
    builtin_specification,
    method_file_text,
    specification_data,
    specification_from_toml,
    specification_to_toml,
)
from ubf_verify.methods.registry import load_method, method_ids, resolve_method
from ubf_verify.simulation import simulate

runner = CliRunner()


def _file(tmp_path, V: str, name: str = "mine", n: str = "derived") -> str:
    text = method_file_text("tangent")
    text = text.replace('name = "tangent"\nlabel', f'name = "{name}"\nlabel', 1)
    text = text.replace('V = "k**2/pi*tan(pi*E**2/2)"', f'V = "{V}"')
    text = text.replace('n = "derived"', f'n = "{n}"')
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return str(path)


def test_ids_of_every_controller_observer_combination():
    assert method_ids() == [
        "pbf", "pbf-noobs", "tbf", "tbf-obs", "quadratic", "quadratic-noobs", "tangent",
        "tangent-noobs",
    ]  # fmt: skip
    assert resolve_method("tbf-obs").observer is True
    assert resolve_method("tangent-noobs").observer is False
    with pytest.raises(UserInputError, match="already has observer"):
        resolve_method("pbf-obs")


def test_a_written_method_file_reads_back_to_the_same_specification(tmp_path):
    spec = replace(builtin_specification("tbf"), name="mine", label='say "hi" \\ there',
                   hbar1=False, observer=True, source="mine.toml")  # fmt: skip
    text = specification_to_toml(spec)
    assert tomllib.loads(text) == specification_data(spec)
    assert specification_from_toml(text, source="mine.toml") == spec
    method = load_method(_file(tmp_path, "z**2/2", name="quad"))
    again = specification_from_toml(method.to_toml(), source=method.specification.source)
    assert again == method.specification


def test_methods_command_lists_and_shows():
    out = runner.invoke(app, ["methods"])
    assert out.exit_code == 0 and "tangent" in out.output and "pbf-noobs" in out.output
    shown = runner.invoke(app, ["methods", "show", "pbf"])
    assert shown.exit_code == 0 and 'V = "(k**2/2)*log(1/(1 - E**2))"' in shown.output
    bad = runner.invoke(app, ["methods", "show", "pbff"])
    assert bad.exit_code == 2 and "did you mean 'pbf'" in bad.output


def test_a_file_with_the_universal_barrier_reproduces_pbf(tmp_path):
    path = _file(tmp_path, "(k**2/2)*log(1/(1-E**2))", name="copy")
    a = simulate("paper", path, t_final=20.0, backend="fused")
    b = simulate("paper", "pbf", t_final=20.0, backend="fused")
    scale = np.abs(b.eta).max(axis=0) + 1e-9
    assert np.max(np.abs(a.eta - b.eta) / scale) < 1e-7
    assert a.metrics()["method"] == "copy"


def test_a_file_in_z_and_k_is_the_same_barrier(tmp_path):
    a = load_method(_file(tmp_path, "(k**2/2)*log(k**2/(k**2 - z**2))", name="inz"))
    b = load_method("pbf")
    z = np.array([-0.3, 0.1, 0.7])
    np.testing.assert_allclose(a.barrier.V(z, 1.2), b.barrier.V(z, 1.2), rtol=1e-14)
    np.testing.assert_allclose(a.barrier.n(z, 1.2, 0.4), b.barrier.n(z, 1.2, 0.4), rtol=1e-12)


def test_simulate_with_a_method_file_from_the_cli(tmp_path):
    path = _file(tmp_path, "k**2/pi*tan(pi*E**2/2)", name="tan2")
    out = runner.invoke(app, ["simulate", "--case", "paper", "--method", path, "--t-final", "10",
                              "--json"])  # fmt: skip
    assert out.exit_code == 0, out.output
    metrics = json.loads(out.output)
    assert metrics["method"] == "tan2" and metrics["violated"] is False


@pytest.mark.parametrize(
    ("V", "reason"),
    [
        ("__import__('os').system('true')", "only plain function names can be called"),
        ("k**2*x**2", "unknown name 'x'"),
        ("log(1/(1-E**2))/(2*E**2)*k", "no finite limit at z = 0"),
        ("k**2*log(E**2)", "not defined (has no Taylor series) near E = 0"),
        ("k**2*tan(pi*E**2)", "not finite near E = 0.707"),
        ("E**3*k + exp(E) - 1", "k**p times a function of E"),
    ],
)
def test_a_malformed_barrier_is_refused_in_one_line(tmp_path, V, reason):
    path = _file(tmp_path, V.replace('"', "'"))
    out = runner.invoke(app, ["simulate", "--case", "paper", "--method", path, "--json"])
    assert out.exit_code == 2
    lines = out.output.strip().splitlines()
    assert len(lines) == 1, out.output
    assert path in lines[0] and "barrier.V" in lines[0] and reason in lines[0]
    assert "Traceback" not in out.output


def test_method_file_keys_are_checked(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\n[barrier]\nV = "z**2/2"\n[law]\nobserve = true\n')
    with pytest.raises(UserInputError, match=r"law\.observe: unknown key 'observe' \(did you mean"):
        load_method(str(path))
    path.write_text('name = "x"\n[barrier]\nV = "z**2/2"\n[law]\nn = "auto"\n')
    with pytest.raises(
        UserInputError, match=r"law\.n: unknown value 'auto'; choose one of derived, zero"
    ):
        load_method(str(path))
    path.write_text('name = "x"\n[barrier]\nname = 3\nV = "z**2/2"\n')
    with pytest.raises(UserInputError, match=r"barrier\.name: expected a string, got number 3$"):
        load_method(str(path))
    path.write_text('name = "x"\n[barrier]\nname = "y"\n')
    with pytest.raises(UserInputError, match=r"bad\.toml: barrier\.V: missing required key$"):
        load_method(str(path))
    path.write_text('name = "x"\n[barrier]\nV = "z**2/2"\n[law]\nhbar1 = "yes"\n')
    with pytest.raises(UserInputError, match=r"law\.hbar1: expected a boolean, got string 'yes'$"):
        load_method(str(path))


def test_n_zero_design_has_no_compensation():
    defn = define_barrier("log(1/(1 - E**2))/2", name="t", derive_n=False)
    assert defn.g.is_zero
    with pytest.raises(BarrierDefinitionError, match="does not depend on the error"):
        define_barrier("k**2", name="flat")
