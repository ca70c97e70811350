"""The array cache (issue 14): damaged entries are rebuilt, and entries are keyed by code."""

import json
import logging
import sys

import numpy as np
import pytest

from hmmskill.io.cache import ArrayCache, code_digest

KEY = {"what": "drive", "seed": 1}


class Maker:
    """A ``make`` that counts its calls."""

    def __init__(self):
        self.calls = 0

    def __call__(self):
        self.calls += 1
        return {"y": np.arange(1000.0), "n": np.array([3])}


def check(arrays):
    np.testing.assert_array_equal(arrays["y"], np.arange(1000.0))
    assert arrays["n"].tolist() == [3]


def truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def corrupt_middle(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def drop_array(folder):
    np.savez(folder / "arrays.npz", y=np.arange(1000.0))  # "n" is missing


DAMAGE = {
    "truncated arrays.npz": lambda folder: truncate(folder / "arrays.npz"),
    "a flipped byte": lambda folder: corrupt_middle(folder / "arrays.npz"),
    "no arrays.npz": lambda folder: (folder / "arrays.npz").unlink(),
    "no key.json": lambda folder: (folder / "key.json").unlink(),
    "an array missing": drop_array,
    "empty arrays.npz": lambda folder: (folder / "arrays.npz").write_bytes(b""),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_damaged_entry_is_logged_and_rebuilt(tmp_path, caplog, damage):
    cache, make = ArrayCache(tmp_path), Maker()
    check(cache.get_or_make("drives", KEY, make))
    folder = cache.entry("drives", KEY)
    DAMAGE[damage](folder)
    with caplog.at_level(logging.WARNING, logger="hmmskill.io.cache"):
        check(cache.get_or_make("drives", KEY, make))
    assert make.calls == 2
    assert any("damaged entry" in r.getMessage() and folder.name in r.getMessage()
               for r in caplog.records)
    check(cache.get_or_make("drives", KEY, make))  # whole again: a hit
    assert make.calls == 2
    assert sorted(p.name for p in folder.parent.iterdir()) == [folder.name]  # nothing aside


def test_the_manifest_lists_the_arrays_and_the_code(tmp_path):
    cache = ArrayCache(tmp_path)
    cache.get_or_make("drives", KEY, Maker(), code=("hmmskill.io.cache", "numpy"))
    manifest = json.loads((cache.entry("drives", KEY, ("hmmskill.io.cache", "numpy"))
                           / "key.json").read_text())
    assert manifest["arrays"] == {"y": ["float64", [1000]], "n": ["int64", [1]]}
    assert manifest["key"]["seed"] == 1
    assert manifest["key"]["__code__"]["modules"] == ["hmmskill.io.cache", "numpy"]


def test_an_entry_of_the_old_layout_still_loads(tmp_path):
    cache, make = ArrayCache(tmp_path), Maker()
    folder = cache.entry("drives", KEY)
    folder.mkdir(parents=True)
    np.savez(folder / "arrays.npz", **make())
    (folder / "key.json").write_text(json.dumps(KEY))  # the key alone, as before
    check(cache.get_or_make("drives", KEY, make))
    assert make.calls == 1


@pytest.fixture
def module(tmp_path, monkeypatch):
    """A module of our own, on the path, whose source the test can change."""
    (tmp_path / "src").mkdir()
    path = tmp_path / "src" / "simulated_world.py"
    path.write_text("def step(x):\n    return x + 1\n")
    monkeypatch.syspath_prepend(str(tmp_path / "src"))
    yield path
    sys.modules.pop("simulated_world", None)


def test_a_change_to_the_code_is_a_miss(tmp_path, module):
    cache, make = ArrayCache(tmp_path / "cache"), Maker()
    code = ("simulated_world",)
    cache.get_or_make("drives", KEY, make, code=code)
    cache.get_or_make("drives", KEY, make, code=code)
    assert make.calls == 1
    module.write_text("def step(x):\n    return x + 2  # the simulation changed\n")
    cache.get_or_make("drives", KEY, make, code=code)
    assert make.calls == 2
    cache.get_or_make("drives", KEY, make)  # no code named: a key of its own
    assert make.calls == 3


def test_a_package_is_hashed_with_all_its_files(tmp_path, monkeypatch):
    package = tmp_path / "src" / "world_pkg"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "sub" / "physics.py").write_text("G = 9.81\n")
    monkeypatch.syspath_prepend(str(tmp_path / "src"))
    try:
        before = code_digest(["world_pkg"])
        (package / "sub" / "physics.py").write_text("G = 9.80\n")
        assert code_digest(["world_pkg"]) != before
    finally:
        sys.modules.pop("world_pkg", None)


def test_functions_and_third_party_modules_count_too():
    import numpy

    def f():
        return 1

    def g():
        return 2

    assert code_digest([f]) != code_digest([g])
    assert code_digest([numpy]) == code_digest(["numpy"])
    assert code_digest(["hmmskill.worlds.sm2"]) != code_digest(["hmmskill.worlds.difference"])
    with pytest.raises(TypeError, match="modules, module names or functions"):
        code_digest([3])


def test_the_sm2_studies_key_their_operations_by_the_simulations_code():
    from studies import sm2

    assert "hmmskill.worlds.sm2" in sm2.SIMULATION
