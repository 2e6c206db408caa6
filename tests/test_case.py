"""Case files: built-ins, round trips and validation of every class of bad input."""

import copy
import math
import tomllib

import numpy as np
import pytest

from ubf_verify.case import (
    BUILTIN_CASES,
    SOLVER_METHODS,
    Case,
    CaseError,
    Gains,
    SolverOptions,
    case_from_toml,
    case_text,
    default_tail_start,
    list_cases,
    load_case,
)
from ubf_verify.case.schema import SCHEMA
from ubf_verify.vessel import VesselParams, cybership2

PAPER = tomllib.loads(case_text("paper"))


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else repr(v))
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v)


def dump(data):
    """Minimal TOML writer for the flat case layout (scalars, then one level of tables)."""
    lines = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def write(tmp_path, data, name="my.toml"):
    path = tmp_path / name
    path.write_text(dump(data) if isinstance(data, dict) else data, encoding="utf-8")
    return path


def paper(**changes):
    """A deep copy of the paper case's data with dotted-key changes (None deletes)."""
    data = copy.deepcopy(PAPER)
    for dotted, value in changes.items():
        *tables, key = dotted.split("__")
        target = data
        for table in tables:
            target = target[table]
        if value is None:
            del target[key]
        else:
            target[key] = value
    return data


def error_for(tmp_path, data, **overrides):
    path = write(tmp_path, data)
    with pytest.raises(CaseError) as info:
        load_case(path, **overrides)
    err = info.value
    assert err.source == str(path)
    assert str(err).startswith(f"{path}: ")
    return err


# ---------------------------------------------------------------------------------------
# built-in cases


@pytest.mark.parametrize("name", BUILTIN_CASES)
def test_builtin_loads_and_round_trips(name):
    case = load_case(name)
    assert case.name == name
    assert case.source == f"built-in:{name}"
    assert case.t_final == 300.0 and case.tail_start == 100.0
    np.testing.assert_array_equal(case.eta0, [2.0, 3.0, 0.0])
    np.testing.assert_array_equal(case.nu0, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(case.gains.H1, [4.0, 4.0, 4.0])
    np.testing.assert_array_equal(case.gains.H2, [2.0, 2.0, 2.0])
    assert case.gains.kappa1 == 40.0 and case.gains.beta == 0.0
    assert case.vessel == cybership2
    assert case.solver == SolverOptions()
    assert case.reference.texts == tuple(PAPER["reference"][a] for a in ("x", "y", "psi"))
    text = case.to_toml()
    again = case_from_toml(text)
    assert again == case
    assert again.to_toml() == text
    assert again.reference.texts == case.reference.texts
    assert again.lower.texts == case.lower.texts


def _every_table():
    """A case with every key the writer can write: each optional table, a scaled
    disturbance, an absent actuator limit and a description that needs escapes."""
    extra = (
        "[plant]\nrelative = { m = 0.2 }\n"
        '[actuator]\ntau_max = [30.0, 20.0, "inf"]\n'
        "[noise]\neta = [0.02, 0.02, 0.002]\nnu = [0.005, 0.005, 0.0005]\nseed = 3\n"
    )
    case = case_from_toml(load_case("paper", t_final=40.0).to_toml() + extra)
    return case.replace(disturbance_scale=0.5, description='say "hi" \\ there, \u00e9\tt')


@pytest.mark.parametrize("name", [*BUILTIN_CASES, "every-table"])
def test_written_case_reads_back_with_tomllib_to_its_data(name):
    case = _every_table() if name == "every-table" else load_case(name)
    text = case.to_toml()
    data = tomllib.loads(text)
    assert data == case.file_data()
    assert list(data) == [key for key, _ in SCHEMA[""] if key in data]
    for section, table in data.items():
        if isinstance(table, dict):
            assert list(table) == [key for key, _ in SCHEMA[section] if key in table]
    assert data["t_final"] == case.t_final
    assert data["constraints"]["lower"] == list(case.lower.texts)
    again = case_from_toml(text)
    assert again == case and again.to_toml() == text
    if name == "every-table":
        assert data["actuator"]["tau_max"] == [30.0, 20.0, "inf"]
        assert data["disturbance"]["scale"] == 0.5
        assert data["noise"]["seed"] == 3
        assert data["plant"]["m"] == pytest.approx(1.2 * case.vessel.m)
        assert data["description"] == 'say "hi" \\ there, \u00e9\tt'


def test_builtin_constraints_follow_section_7():
    t = np.linspace(0, 300, 7)
    sym = load_case("symmetric-tv")
    np.testing.assert_array_equal(sym.lower.jet(t), sym.upper.jet(t))
    np.testing.assert_allclose(sym.lower.value(t)[:, 0], 1.4 + 0.6 * np.sin(0.05 * t))
    ati = load_case("asymmetric-ti")
    np.testing.assert_array_equal(ati.lower.value(0.0), [0.9, 3.2, 0.2])
    np.testing.assert_array_equal(ati.upper.value(0.0), [1.2, 3.6, 0.3])
    assert ati.lower.is_constant and ati.upper.is_constant
    sti = load_case("symmetric-ti")
    np.testing.assert_array_equal(sti.lower.value(0.0), [1.2, 3.6, 0.3])
    np.testing.assert_array_equal(sti.upper.value(0.0), [1.2, 3.6, 0.3])
    unc = load_case("unconstrained")
    assert unc.lower.is_infinite.all() and unc.upper.is_infinite.all()
    pap = load_case("paper")
    np.testing.assert_allclose(pap.upper.value(t)[:, 1], 3.5 + np.sin(0.05 * t))
    for name in BUILTIN_CASES[1:]:
        other = load_case(name)
        assert other.reference == pap.reference and other.disturbance == pap.disturbance


def test_list_cases_and_case_text():
    rows = list_cases()
    assert [name for name, _ in rows] == list(BUILTIN_CASES)
    assert all(isinstance(text, str) and text for _, text in rows)
    assert case_text("paper").startswith('name = "paper"')
    with pytest.raises(CaseError, match="did you mean 'paper'"):
        case_text("papr")


def test_load_case_passes_case_through_and_overrides():
    case = load_case("paper")
    assert load_case(case) is case
    short = load_case(case, t_final=30.0)
    assert short.t_final == 30.0 and short.tail_start == pytest.approx(10.0)
    assert load_case("paper", t_final=30).tail_start == pytest.approx(10.0)
    assert load_case("paper", t_final=30, tail_start=5).tail_start == 5.0
    assert load_case("paper", t_final=None).t_final == 300.0
    with pytest.raises(CaseError) as info:
        load_case("paper", t_final=-1.0)
    assert info.value.key == "t_final"
    with pytest.raises(CaseError) as info:
        load_case("paper", tfinal=10.0)
    assert info.value.key == "tfinal" and "t_final" in info.value.reason


def test_explicit_tail_start_conflicts_with_override(tmp_path):
    path = write(tmp_path, paper(tail_start=50.0))
    assert load_case(path).tail_start == 50.0
    with pytest.raises(CaseError) as info:
        load_case(path, t_final=40.0)
    assert info.value.key == "tail_start"
    # an explicit value equal to the default follows t_final
    assert load_case(write(tmp_path, paper(tail_start=100.0)), t_final=30).tail_start == 10.0


def test_default_tail_start():
    assert default_tail_start(300.0) == 100.0
    assert default_tail_start(100.0) == pytest.approx(100.0 / 3)
    assert default_tail_start(30.0) == pytest.approx(10.0)


def test_file_round_trip_with_explicit_vessel(tmp_path):
    coefficients = cybership2.as_dict() | {"m": 30.0}
    data = paper(vessel=coefficients, title="t", description='say "hi" \\ there')
    data["constraints"]["lower"] = ["0.9", 3, "inf"]
    data["constraints"]["upper"] = [1.2, math.inf, "0.3 + 0*t"]
    data["initial"].pop("nu")
    data["gains"].pop("beta")
    del data["solver"]
    case = load_case(write(tmp_path, data))
    assert case.vessel == VesselParams(**coefficients)
    np.testing.assert_array_equal(case.lower.is_infinite, [False, False, True])
    np.testing.assert_array_equal(case.upper.is_infinite, [False, True, False])
    assert case.lower.texts == ("0.9", "3", "inf")
    np.testing.assert_array_equal(case.nu0, 0.0)
    assert case.gains.beta == 0.0
    assert case.description == 'say "hi" \\ there'
    text = case.to_toml()
    assert "preset" not in text
    again = load_case(write(tmp_path, text, "again.toml"))
    assert again == case
    assert again.to_toml() == text


def test_integers_accepted_for_numbers(tmp_path):
    data = paper(t_final=300, initial={"eta": [2, 3, 0], "nu": [0, 0, 0]})
    data["gains"] = {"H1": [4, 4, 4], "H2": [2, 2, 2], "kappa1": 40, "beta": 0}
    case = load_case(write(tmp_path, data))
    assert case == load_case("paper")
    assert isinstance(case.t_final, float) and case.eta0.dtype == np.float64


def test_title_defaults_to_name(tmp_path):
    case = load_case(write(tmp_path, paper(title=None, description=None)))
    assert case.title == "paper" and case.description == ""


# ---------------------------------------------------------------------------------------
# bad input: every error names the source, the key and the reason


def test_missing_file_lists_builtins(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(CaseError) as info:
        load_case(missing)
    assert info.value.source == str(missing)
    assert "no such case file" in str(info.value)
    assert all(name in str(info.value) for name in BUILTIN_CASES)
    with pytest.raises(CaseError, match="directory"):
        load_case(tmp_path)


def test_invalid_toml_names_file(tmp_path):
    err = error_for(tmp_path, 'name = "x"\nt_final = = 3\n')
    assert err.key == ""
    assert "invalid TOML" in err.reason


@pytest.mark.parametrize(
    ("data", "key", "fragment"),
    [
        (paper(tfinal=3.0), "tfinal", "did you mean 't_final'"),
        (paper(reference__z="t"), "reference.z", "valid keys here: x, y, psi"),
        (paper(constraints__lowr=[1, 1, 1]), "constraints.lowr", "did you mean 'lower'"),
        (paper(initial__et=[1, 1, 1]), "initial.et", "did you mean 'eta'"),
        (paper(gains__H3=[1, 1, 1]), "gains.H3", "unknown key"),
        (paper(gains__kappa=1.0), "gains.kappa", "did you mean 'kappa1'"),
        (paper(disturbance__q="t"), "disturbance.q", "unknown key"),
        (paper(solver__metod="RK45"), "solver.metod", "did you mean 'method'"),
        (paper(vessel={"mass": 1.0}), "vessel.mass", "unknown key"),
    ],
)
def test_unknown_keys(tmp_path, data, key, fragment):
    err = error_for(tmp_path, data)
    assert err.key == key
    assert fragment in err.reason


@pytest.mark.parametrize(
    "dotted",
    [
        "name",
        "t_final",
        "reference",
        "reference__psi",
        "constraints",
        "constraints__upper",
        "initial",
        "initial__eta",
        "gains",
        "gains__kappa1",
        "gains__H1",
        "disturbance",
        "disturbance__u",
        "vessel",
    ],
)
def test_missing_required_keys(tmp_path, dotted):
    err = error_for(tmp_path, paper(**{dotted: None}))
    assert err.key == dotted.replace("__", ".")
    assert err.reason == "missing required key"


def test_missing_vessel_coefficients(tmp_path):
    coefficients = cybership2.as_dict()
    del coefficients["N_rr"], coefficients["Iz"]
    err = error_for(tmp_path, paper(vessel=coefficients))
    assert err.key == "vessel.Iz"
    assert "N_rr" in err.reason and "preset" in err.reason
    err = error_for(tmp_path, paper(vessel={}))
    assert err.key == "vessel.m"


@pytest.mark.parametrize(
    ("data", "key", "fragment"),
    [
        (paper(name=3), "name", "expected a string"),
        (paper(name="has space"), "name", "letters, digits"),
        (paper(title=True), "title", "expected a string"),
        (paper(t_final="300"), "t_final", "expected a number, got string"),
        (paper(t_final=True), "t_final", "got boolean"),
        (paper(reference=3), "reference", "expected a table"),
        (paper(reference__x=True), "reference.x", "got boolean"),
        (paper(reference__x=[1.0]), "reference.x", "got array"),
        (paper(constraints__lower="inf"), "constraints.lower", "expected a list"),
        (paper(constraints__lower=[1.0, 2.0]), "constraints.lower", "exactly 3 entries"),
        (paper(constraints__upper=[1.0, 2.0, 3.0, 4.0]), "constraints.upper", "exactly 3"),
        (paper(constraints__lower=[1.0, True, 1.0]), "constraints.lower[1]", "got boolean"),
        (paper(initial__eta=[2.0, 3.0]), "initial.eta", "exactly 3 entries"),
        (paper(initial__eta=["2", 3.0, 0.0]), "initial.eta[0]", "expected a number"),
        (paper(initial__nu=[0.0, False, 0.0]), "initial.nu[1]", "got boolean"),
        (paper(initial__eta=2.0), "initial.eta", "expected a list"),
        (paper(gains__H1=4.0), "gains.H1", "expected a list"),
        (paper(gains__kappa1="40"), "gains.kappa1", "expected a number"),
        (paper(gains__beta=[0.0]), "gains.beta", "expected a number"),
        (paper(solver__method=3), "solver.method", "expected a string"),
        (paper(solver__rtol="1e-8"), "solver.rtol", "expected a number"),
        (paper(vessel__preset=1), "vessel.preset", "expected a string"),
        (paper(vessel=cybership2.as_dict() | {"m": "23.8"}), "vessel.m", "expected a number"),
    ],
)
def test_wrong_types_and_lengths(tmp_path, data, key, fragment):
    err = error_for(tmp_path, data)
    assert err.key == key
    assert fragment in err.reason


@pytest.mark.parametrize(
    ("data", "key", "fragment"),
    [
        (paper(t_final=0.0), "t_final", "positive"),
        (paper(t_final=-5.0), "t_final", "positive"),
        (paper(t_final=math.inf), "t_final", "finite"),
        (paper(t_final=math.nan), "t_final", "finite"),
        (paper(tail_start=-1.0), "tail_start", "0 <= tail_start < t_final"),
        (paper(tail_start=300.0), "tail_start", "0 <= tail_start < t_final"),
        (paper(tail_start=400.0), "tail_start", "0 <= tail_start < t_final"),
        (paper(gains__H1=[4.0, 0.0, 4.0]), "gains.H1[1]", "positive"),
        (paper(gains__H2=[2.0, 2.0, -2.0]), "gains.H2[2]", "positive"),
        (paper(gains__H2=[2.0, math.nan, 2.0]), "gains.H2[1]", "finite"),
        (paper(gains__kappa1=0.0), "gains.kappa1", "positive"),
        (paper(gains__beta=-0.1), "gains.beta", ">= 0"),
        (paper(solver__method="RK44"), "solver.method", "did you mean 'RK45'"),
        (paper(solver__method="rk45"), "solver.method", "choose one of"),
        (paper(solver__rtol=1.0), "solver.rtol", "[2.22e-14, 1)"),
        (paper(solver__rtol=0.0), "solver.rtol", "[2.22e-14, 1)"),
        (paper(solver__atol=0.0), "solver.atol", "positive"),
        (paper(solver__max_step=-0.5), "solver.max_step", "at least 1e-06 s"),
        (paper(solver__max_step=math.inf), "solver.max_step", "finite"),
        (paper(vessel__preset="cybership3"), "vessel.preset", "did you mean 'cybership2'"),
        (paper(vessel__m=23.8), "vessel.m", "not both"),
        (paper(vessel=cybership2.as_dict() | {"m": -1.0}), "vessel", "positive"),
        (paper(vessel=cybership2.as_dict() | {"X_u": math.inf}), "vessel.X_u", "finite"),
    ],
)
def test_out_of_range_values(tmp_path, data, key, fragment):
    err = error_for(tmp_path, data)
    assert err.key == key
    assert fragment in err.reason


def _bounds(lower=None, upper=None):
    data = paper()
    if lower is not None:
        data["constraints"]["lower"] = lower
    if upper is not None:
        data["constraints"]["upper"] = upper
    return data


def test_bound_not_positive_names_bound_time_and_value(tmp_path):
    err = error_for(tmp_path, _bounds(lower=[0.85, "0.5 - t", 0.2]))
    assert err.key == "constraints.lower[1]"
    assert "bound '0.5 - t' falls below 1e-09 at t = 0.5 s" in err.reason
    assert "bounds must stay >= 1e-09 on [0, t_final] = [0, 300] s" in err.reason
    assert str(err) == f"{err.source}: constraints.lower[1]: {err.reason}"


def test_bound_negative_constant(tmp_path):
    err = error_for(tmp_path, _bounds(upper=[1.2, 3.6, -0.3]))
    assert err.key == "constraints.upper[2]"
    assert "falls below 1e-09 at t = 0 s (value -0.3" in err.reason


def test_bound_dip_between_grid_points_is_found(tmp_path):
    # positive on every point of a 0.01 s grid, below the floor on (0.004895, 0.005105) s
    err = error_for(tmp_path, _bounds(upper=["(t - 0.005)**2 - 1e-8 + 0.8", 3.6, 0.3],
                                      lower=[0.85, 4.0, "(t - 0.005)**2 - 1e-8"]))  # fmt: skip
    assert err.key == "constraints.lower[2]"
    assert "at t = 0.004895119 s" in err.reason


def test_bound_late_failure_on_long_horizon(tmp_path):
    err = error_for(tmp_path, _bounds(lower=[0.85, 4.0, "0.2 - 0.001*t"]))
    assert err.key == "constraints.lower[2]"
    assert "at t = 200 s" in err.reason


@pytest.mark.parametrize(
    ("data", "key", "fragment"),
    [
        (_bounds(upper=["sin(t", 3.6, 0.3]), "constraints.upper[0]", "syntax error"),
        (_bounds(upper=["1 + y", 3.6, 0.3]), "constraints.upper[0]", "unknown name 'y'"),
        (_bounds(lower=[math.nan, 3.6, 0.3]), "constraints.lower[0]", "finite"),
        (_bounds(lower=[0.85, 4.0, "-inf"]), "constraints.lower[2]", "must be the whole text"),
        (_bounds(lower=[0.85, "log(t - 10)", 0.2]), "constraints.lower[1]", "not finite"),
        (_bounds(lower=[0.85, "1 + sqrt(t)", 0.2]), "constraints.lower[1]", "first derivative"),
        (_bounds(lower=[0.85, "1 + t*sqrt(t)", 0.2]), "constraints.lower[1]", "second"),
        (paper(reference__x="inf"), "reference.x", "only accepted for constraint bounds"),
        (paper(reference__y="__import__('os')"), "reference.y", "unknown function"),
        (paper(reference__psi="log(t - 10)"), "reference.psi", "not finite at t = 0 s"),
        (paper(reference__psi="sqrt(t)"), "reference.psi", "first derivative is not finite"),
        (paper(disturbance__v="1/(t - 100)**2"), "disturbance.v", "exceeds 1e+09 in magnitude"),
        (paper(disturbance__u="t^2"), "disturbance.u", "'**'"),
        (paper(disturbance__u=math.inf), "disturbance.u", "finite"),
    ],
)
def test_bad_signals(tmp_path, data, key, fragment):
    err = error_for(tmp_path, data)
    assert err.key == key
    assert fragment in err.reason


@pytest.mark.parametrize(
    ("eta", "key", "axis"),
    [
        ([2.0, 7.0, 0.0], "initial.eta[1]", "z1_y(0)"),
        ([0.0, 3.0, 0.0], "initial.eta[0]", "z1_x(0)"),
        ([2.0, 3.0, -0.25], "initial.eta[2]", "z1_psi(0)"),
    ],
)
def test_initial_state_outside_constraints(tmp_path, eta, key, axis):
    err = error_for(tmp_path, paper(initial__eta=eta))
    assert err.key == key
    assert axis in err.reason
    assert "Theorem 2 requires |E_i(0)| < 1" in err.reason


def test_initial_state_on_the_boundary_is_rejected(tmp_path):
    data = _bounds(lower=[0.9, 3.2, 0.2], upper=[1.2, 3.6, 0.3])
    data["initial"]["eta"] = [2.0, 3.0, 0.3]
    err = error_for(tmp_path, data)
    assert err.key == "initial.eta[2]"
    assert "(-0.2, 0.3) rad" in err.reason


def test_initial_state_free_without_bounds(tmp_path):
    data = _bounds(lower=["inf"] * 3, upper=["inf"] * 3)
    data["initial"]["eta"] = [100.0, -50.0, 3.0]
    assert load_case(write(tmp_path, data)).eta0[0] == 100.0


# ---------------------------------------------------------------------------------------
# dataclasses


def test_replace_revalidates():
    case = load_case("paper")
    changed = case.replace(gains=Gains([1, 1, 1], [1, 1, 1], 10.0, beta=0.1))
    assert changed.gains.beta == 0.1 and changed.name == "paper"
    assert changed != case
    with pytest.raises(CaseError) as info:
        case.replace(t_final=-1.0)
    assert info.value.key == "t_final" and info.value.source == "built-in:paper"
    with pytest.raises(CaseError) as info:
        case.replace(eta0=np.array([2.0, 9.0, 0.0]))
    assert info.value.key == "initial.eta[1]"
    with pytest.raises(CaseError) as info:
        case.replace(tfinal=3.0)
    assert info.value.key == "tfinal"
    with pytest.raises(CaseError) as info:
        case.replace(reference=case.lower.__class__.from_texts(
            ["inf", "t", "t"], where="r", allow_inf=True))  # fmt: skip
    assert info.value.key == "reference.x"


def test_case_is_frozen_with_readonly_arrays():
    case = load_case("paper")
    with pytest.raises(AttributeError):
        case.t_final = 3.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        case.eta0[0] = 1.0
    with pytest.raises(ValueError):
        case.gains.H1[0] = 1.0
    assert isinstance(hash(case), int)


def test_gains_and_solver_options_validate_directly():
    with pytest.raises(CaseError) as info:
        Gains([1.0, 2.0, 3.0], [1.0, 1.0, 1.0], 0.0)
    assert info.value.key == "gains.kappa1"
    with pytest.raises(CaseError) as info:
        Gains([1.0, 2.0], [1.0, 1.0, 1.0], 1.0)
    assert info.value.key == "gains.H1"
    assert Gains((1, 2, 3), (1, 1, 1), 2) == Gains([1.0, 2.0, 3.0], [1.0, 1.0, 1.0], 2.0)
    with pytest.raises(CaseError) as info:
        SolverOptions(method="Euler")
    assert info.value.key == "solver.method"
    options = SolverOptions(method="Radau", rtol=1e-6, atol=1e-9, max_step=0.1)
    assert options.as_dict() == {"method": "Radau", "rtol": 1e-6, "atol": 1e-9, "max_step": 0.1}
    assert set(SOLVER_METHODS) == {"RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA"}


def test_case_error_format():
    err = CaseError("my.toml", "constraints.lower[1]", "bad")
    assert str(err) == "my.toml: constraints.lower[1]: bad"
    assert isinstance(err, ValueError)
    assert str(CaseError("my.toml", "", "bad")) == "my.toml: bad"
    assert isinstance(load_case("paper"), Case)
