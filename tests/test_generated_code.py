"""Generated code in plain sight and out of reach: real private files, checked before use.

A module planted in the kernel cache (other text, open to others, not a regular file) is
never imported and is rebuilt; a pickle planted in numba's cache of a generated module is
removed before numba can load it, while the cache numba wrote itself is reused; a traceback
in a generated kernel names a real file holding its lines; ``methods show --generated``
prints the loop module the compiled backends import.
"""

from __future__ import annotations

import os
import pickle
import stat
import sys
import threading
import traceback

import pytest
from typer.testing import CliRunner

from ubf_verify import cache
from ubf_verify.kernels import generated
from ubf_verify.kernels.generated import kernels_dir, load_generated, module_name

SOURCE = '"""A generated test module."""\n\nVALUE = 41\n\n\ndef value():\n    return VALUE + 1\n'
NUMBA_SOURCE = (
    "import numba\n\n\n@numba.njit(cache=True)\ndef plus_one(x):\n    return x + 1.0\n"
)


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    """A cache folder and key folder of this test only."""
    monkeypatch.setenv("UBF_VERIFY_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    # the test starts as a new process would, without generated modules; afterwards the
    # modules other tests of this process built come back (their caches still hold them, and
    # numba's disk cache needs them in sys.modules)
    ours = generated.PACKAGE + "."
    held = {n: m for n, m in sys.modules.items() if n.startswith(ours)}
    loaded = dict(generated._loaded)
    for name in held:
        sys.modules.pop(name, None)
    generated._loaded.clear()
    yield tmp_path
    for name in [n for n in sys.modules if n.startswith(ours)]:
        sys.modules.pop(name, None)
    sys.modules.update(held)
    generated._loaded.clear()
    generated._loaded.update(loaded)


def _forget(source: str, stem: str) -> None:
    """Drop the module from this process, as a new process would not have it."""
    qualified = f"{generated.PACKAGE}.{module_name(source, stem)}"
    sys.modules.pop(qualified, None)
    generated._loaded.pop(qualified, None)


def _planted_text(marker) -> str:
    return f"import pathlib\npathlib.Path({str(marker)!r}).touch()\nVALUE = 0\n"


@pytest.mark.parametrize(
    "how",
    ["other text", "other text, mode 0644", "right text, mode 0644", "right text, other owner"],
)
def test_a_planted_module_is_not_imported_and_is_rebuilt(private_cache, how):
    marker = private_cache / "planted-module-ran"
    path = kernels_dir() / f"{module_name(SOURCE, 'planted')}.py"
    assert stat.S_IMODE(os.stat(path.parent).st_mode) == 0o700
    path.write_text(SOURCE if how.startswith("right") else _planted_text(marker))
    os.chmod(path, 0o644 if "0644" in how else 0o600)
    if "owner" in how:
        if os.getuid() != 0:
            pytest.skip("giving a file to another user needs root")
        os.chown(path, 4242, 4242)
    module = load_generated(SOURCE, "planted")
    assert not marker.exists()
    assert module.value() == 42
    info = os.stat(path)
    assert path.read_text() == SOURCE and stat.S_IMODE(info.st_mode) == 0o600
    assert info.st_uid == os.getuid()
    assert module.__file__ == str(path)


def test_a_fifo_in_place_of_a_module_neither_hangs_nor_is_read(private_cache):
    path = kernels_dir() / f"{module_name(SOURCE, 'fifo')}.py"
    os.mkfifo(path)
    done: list = []
    worker = threading.Thread(target=lambda: done.append(load_generated(SOURCE, "fifo")))
    worker.start()
    worker.join(20)
    assert done and done[0].value() == 42
    assert stat.S_ISREG(os.lstat(path).st_mode)


def test_a_foreign_or_open_kernels_folder_is_not_used(private_cache):
    root = private_cache / "cache"
    root.mkdir(mode=0o700)
    (root / "kernels").symlink_to(private_cache)  # another place, as a link
    module = load_generated(SOURCE, "linked")
    assert (root / "kernels") not in __import__("pathlib").Path(module.__file__).parents
    assert not (private_cache / f"{module_name(SOURCE, 'linked')}.py").exists()


def test_a_pickle_planted_in_numbas_cache_is_removed_before_numba_reads_it(private_cache):
    marker = private_cache / "planted-pickle-ran"
    module = load_generated(NUMBA_SOURCE, "nb")
    assert module.plus_one(1.0) == 2.0
    generated.seal_numba_cache(module)
    folder = module.plus_one._cache._cache_path
    index = [f for f in os.listdir(folder) if f.endswith(".nbi")]
    assert len(index) == 1

    # The cache numba wrote and this process sealed is reused by the next import ...
    _forget(NUMBA_SOURCE, "nb")
    again = load_generated(NUMBA_SOURCE, "nb")
    assert again is not module and again.plus_one(1.0) == 2.0
    assert sum(again.plus_one.stats.cache_hits.values()) == 1

    # ... and a pickle planted in its place (numba unpickles the index on compiling) is not.
    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    planted = os.path.join(folder, index[0])
    with open(planted, "wb") as fh:
        pickle.dump(Payload(), fh)
    os.chmod(planted, 0o600)
    _forget(NUMBA_SOURCE, "nb")
    third = load_generated(NUMBA_SOURCE, "nb")
    assert third.plus_one(2.0) == 3.0
    assert not marker.exists()
    assert sum(third.plus_one.stats.cache_hits.values()) == 0  # rebuilt, not loaded


def test_a_traceback_in_a_generated_kernel_names_its_real_file(private_cache):
    from ubf_verify.kernels.scalar import axis_terms_function
    from ubf_verify.methods.registry import load_method

    barrier = load_method("pbf").barrier
    axis_terms_function.cache_clear()
    terms = axis_terms_function(barrier.definition, barrier.derive_n)
    with pytest.raises(TypeError) as info:
        terms(None, 1.0, 0.0, 0.0, 0.0)
    frame = traceback.extract_tb(info.tb)[-1]
    assert os.path.isfile(frame.filename)
    assert frame.filename.startswith(str(private_cache / "cache" / "kernels"))
    assert frame.name == "axis_terms" and frame.line == "az = abs(z)"
    with open(frame.filename, encoding="utf-8") as fh:
        assert fh.read().endswith(terms.source)


def test_the_write_is_atomic(private_cache, monkeypatch):
    """While a module is written, its final name holds nothing or the whole text."""
    path = kernels_dir() / f"{module_name(SOURCE, 'atomic')}.py"
    seen: list = []
    real_fdopen = os.fdopen

    class Spy:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self.fh.__exit__(*exc)

        def write(self, data):
            half = len(data) // 2
            self.fh.write(data[:half])
            self.fh.flush()
            seen.append(path.exists())  # half of it is on disk under the temporary name
            return self.fh.write(data[half:])

    monkeypatch.setattr(cache.os, "fdopen", lambda fd, mode: Spy(real_fdopen(fd, mode)))
    module = load_generated(SOURCE, "atomic")
    assert seen == [False]
    assert module.value() == 42 and path.read_text() == SOURCE
    assert not [p for p in path.parent.iterdir() if p.name.endswith(".tmp")]


def test_methods_show_generated_prints_the_loop_the_compiled_backend_imports(private_cache):
    from ubf_verify.cli import app
    from ubf_verify.methods.registry import load_method
    from ubf_verify.simulation.compiled import loop_module_source

    result = CliRunner().invoke(app, ["methods", "show", "pbf", "--generated"])
    assert result.exit_code == 0, result.output
    text = result.stdout
    for name in ("def jets(t)", "def derived_terms(", "def axis_terms(", "def axis_law(",
                 "def closed_loop_rhs(", "def rhs(t, x, p, out)", "def margin(", "def metric("):
        assert name in text
    from ubf_verify.case import load_case

    source, path = loop_module_source(load_case("paper"), load_method("pbf"))
    assert text == source and f"# {path}" in result.stderr
    assert path.startswith(str(private_cache / "cache" / "kernels"))
    other = CliRunner().invoke(app, ["methods", "show", "tbf", "--generated", "--case",
                                     "symmetric-tv"])  # fmt: skip
    assert other.exit_code == 0 and other.stdout != text
    refused = CliRunner().invoke(app, ["methods", "show", "pbf", "--case", "paper"])
    assert refused.exit_code == 2 and "--generated" in refused.output
