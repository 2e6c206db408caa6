"""The one schema mechanism of the input files (ubf_verify.tables): wording and behaviour."""

from __future__ import annotations

import pytest

from ubf_verify.campaigns import CampaignError
from ubf_verify.case import CaseError
from ubf_verify.errors import InputFileError
from ubf_verify.methods.files import MethodFileError
from ubf_verify.tables import Derived, Key, Reader, Table, choice, subtable

INNER = Table((Key("mode", choice(("a", "b")), default="a"), Key("n", Reader.real)))
SPEC = Table(
    (
        Key("u", Reader.real, required=True),
        Key("v", Reader.real, default=Derived(lambda values: 2 * values["u"])),
        Key("inner", subtable(INNER)),
    ),
    aliases=(("x", "y"), "name them u, v"),
)


def _reason(table: dict, spec: Table = SPEC) -> str:
    with pytest.raises(CaseError) as info:
        Reader("f.toml", CaseError).read(table, spec)
    assert "\n" not in str(info.value)
    return str(info.value)


def test_keys_are_read_in_order_with_defaults_from_earlier_keys():
    assert Reader("f", CaseError).read({"u": 1}, SPEC) == {"u": 1.0, "v": 2.0}
    values = Reader("f", CaseError).read({"inner": {}, "v": 5, "u": 1}, SPEC)
    assert list(values) == ["u", "v", "inner"] and values["inner"] == {"mode": "a"}


def test_one_wording_for_every_kind_of_error():
    assert _reason({"u": 1, "w": 2}) == ("f.toml: w: unknown key 'w'; valid keys here: u, v, inner")
    assert _reason({"u": 1, "innr": {}}) == (
        "f.toml: innr: unknown key 'innr' (did you mean 'inner'?); valid keys here: u, v, inner"
    )
    assert _reason({}) == "f.toml: u: missing required key"
    assert _reason({"u": "1"}) == "f.toml: u: expected a number, got string '1'"
    assert _reason({"u": 1, "inner": 3}) == "f.toml: inner: expected a table [inner], got number 3"
    assert _reason({"u": 1, "inner": {"mode": "c"}}) == (
        "f.toml: inner.mode: unknown value 'c'; choose one of a, b"
    )
    assert _reason({"u": 1, "inner": {"n": [1]}}) == (
        "f.toml: inner.n: expected a number, got array [1]"
    )


def test_old_spellings_are_read_and_a_mix_is_refused():
    assert Reader("f", CaseError).read({"x": 1, "y": 3}, SPEC) == {"u": 1.0, "v": 3.0}
    assert _reason({"x": 1, "v": 3}) == "f.toml: x: mixes the keys x, v; name them u, v"


def test_a_value_from_the_command_line_is_named_by_its_option():
    r = Reader("built-in:c", CampaignError, {"u": "--u"})
    with pytest.raises(CampaignError) as info:
        r.read({"u": "no"}, SPEC)
    assert str(info.value) == "--u: expected a number, got string 'no' (built-in campaign c)"


def test_nested_errors_take_the_file_s_source():
    r = Reader("f.toml", CaseError)
    with pytest.raises(CaseError) as info, r.nested():
        raise CaseError("<gains>", "gains.kappa1", "must be positive, got -1.0")
    assert str(info.value) == "f.toml: gains.kappa1: must be positive, got -1.0"


def test_every_input_file_error_has_the_one_format():
    for error in (CaseError, CampaignError, MethodFileError):
        exc = error("a.toml", "k[1]", "why")
        assert isinstance(exc, InputFileError) and str(exc) == "a.toml: k[1]: why"
        assert str(error("a.toml", "", "why")) == "a.toml: why"
