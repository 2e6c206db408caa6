"""The one bounded reader: special files refused by type, size caps, UTF-8, nesting and
number-length limits before the parser runs, one line naming the file, key and reason."""

import os
import socket
import threading
import time

import pytest

from ubf_verify.case import CaseError, load_case
from ubf_verify.checks.expectations import load_expectation
from ubf_verify.errors import UserInputError
from ubf_verify.files import (
    FileReadError,
    InputKind,
    parse_json,
    parse_toml,
    read_bytes,
    read_text,
    read_toml,
)
from ubf_verify.methods.files import MethodFileError, read_method_file


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "pipe.toml"
    os.mkfifo(path)
    return path


def _fast(fn, *args, **kwargs):
    """Run ``fn`` in a thread; it must return or raise within 5 s (a FIFO must not block)."""
    out: dict = {}

    def target():
        try:
            out["value"] = fn(*args, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            out["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    start = time.monotonic()
    thread.start()
    thread.join(5)
    assert not thread.is_alive(), f"{fn.__name__} blocked"
    assert time.monotonic() - start < 5
    if "error" in out:
        raise out["error"]
    return out["value"]


def test_fifo_is_refused_by_type_without_blocking(fifo):
    with pytest.raises(FileReadError, match="FIFO"):
        _fast(read_text, fifo)


def test_dev_zero_is_refused_by_type():
    with pytest.raises(FileReadError, match="character device"):
        _fast(read_bytes, "/dev/zero")


def test_folder_and_socket_are_refused(tmp_path):
    with pytest.raises(FileReadError, match="a folder"):
        read_text(tmp_path)
    path = tmp_path / "s.sock"
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(path))
        with pytest.raises(FileReadError, match="socket"):
            read_text(path)
    finally:
        sock.close()


def test_size_cap_and_utf8(tmp_path):
    big = tmp_path / "big.toml"
    big.write_bytes(b"a = 1\n" * 100)
    with pytest.raises(FileReadError, match="larger than 100 bytes"):
        read_text(big, InputKind("file", max_bytes=100))
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'a = "\xff"\n')
    with pytest.raises(FileReadError, match="not UTF-8.*0xff on line 1"):
        read_text(bad)
    bom = tmp_path / "bom.toml"
    bom.write_bytes("\ufeffa = 1\n".encode())
    assert read_toml(bom) == {"a": 1}


def test_missing_file_names_it(tmp_path):
    with pytest.raises(FileReadError) as info:
        read_text(tmp_path / "nope.toml", InputKind("method file"))
    assert str(info.value) == f"{tmp_path / 'nope.toml'}: no such method file"


@pytest.mark.parametrize(
    "text, kind, reason",
    [
        ("[" * 5000 + "]" * 5000, "json", "nested deeper than 32 levels"),
        ('{"a": ' * 3000 + "1" + "}" * 3000, "json", "nested deeper than 32 levels"),
        ('{"a": ' + "9" * 5000 + "}", "json", "more than 4000 digits"),
        ('{"a": NaN}', "json", "NaN is not a JSON number"),
        ("a = " + "[" * 5000 + "]" * 5000, "toml", "nested deeper than 32 levels"),
        ("a = " + "{b = " * 3000 + "1" + "}" * 3000, "toml", "nested deeper than 32 levels"),
        (".".join(["a"] * 20000) + " = 1", "toml", "dotted key nested deeper"),
        ("a = " + "9" * 5000, "toml", "more than 4000 digits"),
    ],
)
def test_nesting_and_numbers_are_refused_before_parsing(text, kind, reason):
    parse = parse_json if kind == "json" else parse_toml
    start = time.monotonic()
    with pytest.raises(FileReadError) as info:
        parse(text, source="x")
    assert reason in str(info.value)
    assert "\n" not in str(info.value)
    assert time.monotonic() - start < 1.0


def test_quoted_brackets_do_not_count_as_nesting():
    assert parse_toml('a = "' + "[" * 100 + '"\n# ' + "{" * 100) == {"a": "[" * 100}
    assert parse_json('{"a": "' + "[" * 100 + '"}') == {"a": "[" * 100}


def test_method_case_and_expectation_readers_refuse_a_fifo(fifo, tmp_path):
    with pytest.raises(MethodFileError, match="FIFO"):
        _fast(read_method_file, fifo)
    with pytest.raises(CaseError, match="FIFO"):
        _fast(load_case, fifo)
    with pytest.raises(UserInputError, match="FIFO"):
        _fast(load_expectation, fifo, "universal")
    json_fifo = tmp_path / "pipe.json"
    os.mkfifo(json_fifo)
    with pytest.raises(UserInputError, match="FIFO"):
        _fast(load_expectation, json_fifo, "universal")


def test_expectation_files_deep_or_long_numbers_are_one_line(tmp_path):
    for name, text in {
        "deep.json": "[" * 5000 + "]" * 5000,
        "long.json": '{"universal": {"eq15": ' + "9" * 5000 + "}}",
        "deep.toml": "a = " + "[" * 5000 + "]" * 5000,
        "inline.toml": "a = " + "{b = " * 3000 + "1" + "}" * 3000,
    }.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(UserInputError) as info:
            load_expectation(path, "universal")
        assert str(info.value).startswith(f"expectation file {path}: invalid ")
        assert "\n" not in str(info.value)


def test_method_file_barrier_name_with_nul_is_refused(tmp_path):
    path = tmp_path / "nul.toml"
    path.write_text('name = "nul"\n[barrier]\nname = "a\\u0000b"\nV = "k**2*E**2"\n')
    with pytest.raises(MethodFileError) as info:
        read_method_file(path)
    assert info.value.key == "barrier.name"
