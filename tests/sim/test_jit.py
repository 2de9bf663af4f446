"""The cache key of compiled functions follows the whole package's source, not only the defining file's."""

import sim.jit as jit_module
from sim.jit import SOURCE_DIGEST, _source_digest
from sim.model import diagnostics, rhs
from sim.simulate import integrate_gear


def test_digest_covers_every_source_file(tmp_path, monkeypatch):
    assert SOURCE_DIGEST == _source_digest()
    (tmp_path / "a.py").write_text("x = 1\n")
    monkeypatch.setattr(jit_module, "_PACKAGE", tmp_path)
    before = _source_digest()
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")  # a change in another module changes the key
    assert _source_digest() != before


def test_cached_entry_points_use_the_pinned_key():
    for dispatcher in (diagnostics, rhs, integrate_gear):
        key = dispatcher._cache._index_key((), type("C", (), {"magic_tuple": lambda self: ("m",)})())
        assert key[1] == ("m",) and len(key[2]) == 1 and len(key[2][0]) == 64
