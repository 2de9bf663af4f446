"""The model registry on SQLite and PostgreSQL: registering copies and checks a file and never activates; the
shipped model is registered and active at first start; activate, rollback and archive keep the history; a file
that fails its check (an untrusted type, a pickle, a card of another model) leaves the registry unchanged."""

from __future__ import annotations

import pytest
from model_variants import pickled, untrusted, variant

from monitor.model_card import read_card
from monitor.models import DEFAULT_MODEL
from monitor.serving import card_path
from monitor.store import registry

pytestmark = pytest.mark.db


def _state(store, data_dir):
    with store() as s:
        return ([r.id for r in registry.list_models(s, archived=True)], [a.id for a in registry.history(s)],
                sorted(p.name for p in (data_dir / registry.MODELS).iterdir()))


def test_the_shipped_model_is_registered_and_active_at_first_start(store, tmp_path):
    first = registry.ensure_default(store, tmp_path, DEFAULT_MODEL)
    assert registry.ensure_default(store, tmp_path, DEFAULT_MODEL) == first
    with store() as s:
        [row] = registry.list_models(s)
        assert registry.active_id(s) == row.id == first == read_card(card_path(DEFAULT_MODEL))["model_hash"][:12]
        assert [a.reason for a in registry.history(s)] == ["default"]
        assert (tmp_path / row.path).is_file() and card_path(tmp_path / row.path).is_file()
        served = registry.load(tmp_path, row)
    assert served.version == row.id and served.name == "default"


def test_register_activate_rollback_archive(store, tmp_path):
    default = registry.ensure_default(store, tmp_path, DEFAULT_MODEL)
    path = variant(tmp_path / "upload")
    row, created = registry.register(store, tmp_path, path, read_card(card_path(path)))
    assert created and row.id != default
    again, created_again = registry.register(store, tmp_path, path, read_card(card_path(path)))
    assert not created_again and again.id == row.id
    with store.begin() as s:
        assert registry.active_id(s) == default  # registering never activates
        assert registry.likely_next(s) == [row.id]  # the newest registration: kept loaded by the servers
        with pytest.raises(registry.RegistryError, match="active model") as e:
            registry.archive(s, default)
        assert e.value.status == 409
        registry.activate(s, row.id)
    with store.begin() as s:
        assert registry.active_id(s) == row.id
        assert registry.likely_next(s) == [default, row.id]  # the rollback's target, the newest registration
        assert registry.rollback(s).model_id == default
    with store.begin() as s:
        assert registry.active_id(s) == default
        assert [a.reason for a in registry.history(s)] == ["rollback", "activate", "default"]
        assert registry.archive(s, row.id).state == "archived"
    with store.begin() as s:
        assert [r.id for r in registry.list_models(s)] == [default]
        with pytest.raises(registry.RegistryError, match="archived") as e:
            registry.activate(s, row.id)
        assert e.value.status == 409
        with pytest.raises(registry.RegistryError, match="nothing to roll back") as e:
            registry.rollback(s)  # the only other model is archived
        with pytest.raises(registry.RegistryError, match="no model 'nope'") as e:
            registry.get(s, "nope")
        assert e.value.status == 404


@pytest.mark.parametrize("make, reason", [(untrusted, "Untrusted"), (pickled, "cannot load")])
def test_a_refused_file_leaves_the_registry_unchanged(store, tmp_path, make, reason):
    registry.ensure_default(store, tmp_path, DEFAULT_MODEL)
    before = _state(store, tmp_path)
    path = make(tmp_path / "upload")
    with pytest.raises(registry.RegistryError, match=reason) as e:
        registry.register(store, tmp_path, path, read_card(card_path(path)))
    assert e.value.status == 422
    assert _state(store, tmp_path) == before


def test_a_card_of_another_model_is_refused(store, tmp_path):
    registry.ensure_default(store, tmp_path, DEFAULT_MODEL)
    before = _state(store, tmp_path)
    path = variant(tmp_path / "upload")
    with pytest.raises(registry.RegistryError, match="model_hash is not this model's"):
        registry.register(store, tmp_path, path, read_card(card_path(DEFAULT_MODEL)))
    card = read_card(card_path(path))
    del card["window_s"]
    with pytest.raises(registry.RegistryError, match="lacks window_s"):
        registry.register(store, tmp_path, path, card)
    assert _state(store, tmp_path) == before
