"""Output files appear whole or not at all; JSON never carries NaN or inf."""

import json

import numpy as np
import pytest

from ubf_verify.files import atomic_write, to_jsonable, write_json


def test_a_failing_writer_leaves_no_file_and_keeps_the_old_one(tmp_path):
    path = tmp_path / "out.txt"

    def broken(fh):
        fh.write("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write(path, broken)
    assert list(tmp_path.iterdir()) == []
    path.write_text("old")
    with pytest.raises(RuntimeError):
        atomic_write(path, broken)
    assert path.read_text() == "old" and len(list(tmp_path.iterdir())) == 1


def test_json_has_no_nan_or_inf(tmp_path):
    data = {"a": np.array([1.0, np.inf, np.nan]), "b": np.float64(2.5), "c": np.bool_(True)}
    assert to_jsonable(data) == {"a": [1.0, None, None], "b": 2.5, "c": True}
    path = write_json(tmp_path / "m.json", data)
    assert json.loads(path.read_text())["a"] == [1.0, None, None]
