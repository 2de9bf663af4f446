"""The model registry: classifier files by content, their cards and scores, and which one is active.

A model is registered from a ``.skops`` file and its card only after both load — the model against the trusted
types (:func:`monitor.classifier.load_model`, never pickle), the card naming that very model (its
``model_hash``), rate, window and asset — from a private temporary copy in ``<data_dir>/models/``; only then is
the copy renamed to ``<sha256>.skops`` (atomic) and the row written, so a file that fails leaves the registry as
it was. The id, the version every answer names, is the first 12 hex digits of the model's canonical hash (the
card's ``model_hash``, :func:`monitor.classifier.model_hash`: equal for equal fits, so the shipped model keeps the
version ``epg classify`` gives it, and a re-saved file of the same model is the same model). Registering never
activates: the active model is the newest :class:`~monitor.store.tables.ActivationRow`, and activating or rolling
back appends one, so the history is never rewritten.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path

import sqlalchemy as sa
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from monitor.classifier import model_hash
from monitor.model_card import read_card, write_card
from monitor.serving import ServedModel, card_path, load_served
from monitor.store.tables import ActivationRow, ModelRow
from sim.asset import Asset

MODELS = "models"
#: what a card must hold for the model to be served (the rate and window a request is cut to, the asset)
CARD_KEYS = ("model_hash", "sample_rate_hz", "window_s", "asset")


class RegistryError(ValueError):
    """A registry request refused; ``status`` is the HTTP answer it maps to (404 unknown, 409 conflict with the
    registry's state, 422 a file or card that fails its check)."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_served(served: ServedModel) -> None:
    """The card is this model's and says how to cut its windows; RegistryError (422) otherwise."""
    card = served.card
    missing = [k for k in CARD_KEYS if k not in card]
    if missing:
        raise RegistryError(422, f"the card lacks {', '.join(missing)}")
    try:
        Asset.from_dict(card["asset"])
        rate, window = float(card["sample_rate_hz"]), float(card["window_s"])
    except (TypeError, ValueError, KeyError) as exc:
        raise RegistryError(422, f"the card's rate, window or asset is invalid: {exc}") from None
    if not (rate > 0 and window > 0):
        raise RegistryError(422, f"the card's sample_rate_hz {rate} and window_s {window} must be positive")
    if model_hash(served.model) != card["model_hash"]:
        raise RegistryError(422, "the card's model_hash is not this model's (a card of another model?)")


def register(sessions: sessionmaker[Session], data_dir: Path, model_file: Path, card: dict, *,
             name: str | None = None, scores: dict | None = None) -> tuple[ModelRow, bool]:
    """Register ``model_file`` with ``card``: ``(row, created)``; an identical file already registered is
    returned as it is (``created`` False). RegistryError (422) when the file or card fails its check: nothing
    is left behind."""
    folder = Path(data_dir) / MODELS
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(dir=folder, prefix=".upload-", suffix=".skops")
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        shutil.copyfile(model_file, tmp)
        write_card(card, card_path(tmp))
        try:
            served = load_served(tmp)
        except ValueError as exc:
            raise RegistryError(422, f"model refused: {exc}") from None
        check_served(served)
        sha, model_id = file_sha256(tmp), str(card["model_hash"])[:12]
        with sessions() as s:
            if (row := s.get(ModelRow, model_id)) is not None:
                return row, False
        final = folder / f"{sha}.skops"
        os.replace(card_path(tmp), card_path(final))  # card first: a model file present always has its card
        os.replace(tmp, final)
        row = ModelRow(id=model_id, name=name or str(card.get("name") or Path(model_file).stem), sha256=sha,
                       path=f"{MODELS}/{final.name}", card=card, scores=scores or {})
        try:
            with sessions.begin() as s:
                s.add(row)
        except IntegrityError:  # registered meanwhile by another process: the same model, the same row
            with sessions() as s:
                return s.get(ModelRow, model_id), False
        return row, True
    finally:
        tmp.unlink(missing_ok=True)
        card_path(tmp).unlink(missing_ok=True)


def model_file(data_dir: Path, row: ModelRow) -> Path:
    return Path(data_dir) / row.path


def load(data_dir: Path, row: ModelRow) -> ServedModel:
    """The registered model, loaded and checked, named by its registry id (the version every answer gives)."""
    served = load_served(model_file(data_dir, row))
    return ServedModel(served.model, {**served.card, "version": row.id}, row.name, served.path)


def list_models(s: Session, *, archived: bool = False) -> list[ModelRow]:
    q = sa.select(ModelRow).order_by(ModelRow.created_at, ModelRow.id)
    return list(s.scalars(q if archived else q.where(ModelRow.state != "archived")))


def get(s: Session, model_id: str) -> ModelRow:
    row = s.get(ModelRow, model_id)
    if row is None:
        raise RegistryError(404, f"no model {model_id!r}")
    return row


def history(s: Session, limit: int | None = None) -> list[ActivationRow]:
    """Activations, newest first."""
    q = sa.select(ActivationRow).order_by(ActivationRow.id.desc())
    return list(s.scalars(q.limit(limit) if limit else q))


def active_id(s: Session) -> str | None:
    """The active model's id: the newest activation's (None before any)."""
    return s.scalar(sa.select(ActivationRow.model_id).order_by(ActivationRow.id.desc()).limit(1))


def activate(s: Session, model_id: str, reason: str = "activate") -> ActivationRow:
    """Make ``model_id`` the active model (an archived one is refused, 409); the caller commits."""
    row = get(s, model_id)
    if row.state == "archived":
        raise RegistryError(409, f"model {model_id} is archived: it cannot be activated")
    activation = ActivationRow(model_id=model_id, reason=reason)
    s.add(activation)
    s.flush()
    return activation


def rollback(s: Session) -> ActivationRow:
    """Re-activate the model that was active before the current one (the newest earlier activation of another,
    unarchived model); 409 when there is none. Two rollbacks in a row swap back."""
    rows = history(s)
    if not rows:
        raise RegistryError(409, "no model has been activated yet")
    if (target := _rollback_target(s, rows)) is None:
        raise RegistryError(409, f"model {rows[0].model_id} is the only one ever active: nothing to roll back to")
    return activate(s, target, "rollback")


def _rollback_target(s: Session, rows: list[ActivationRow]) -> str | None:
    current = rows[0].model_id if rows else None
    for a in rows[1:]:
        if a.model_id != current and get(s, a.model_id).state != "archived":
            return a.model_id
    return None


def likely_next(s: Session) -> list[str]:
    """The models likely to be activated next — the rollback's target and the newest registration — which a
    server keeps loaded so that their activation is a swap."""
    newest = s.scalar(sa.select(ModelRow.id).where(ModelRow.state != "archived")
                      .order_by(ModelRow.created_at.desc(), ModelRow.id.desc()).limit(1))
    return [m for m in dict.fromkeys((_rollback_target(s, history(s, 50)), newest)) if m is not None]


def archive(s: Session, model_id: str) -> ModelRow:
    """Archive ``model_id`` (hidden from the list, never activated again; its file stays for the history);
    the active model is refused (409)."""
    row = get(s, model_id)
    if active_id(s) == model_id:
        raise RegistryError(409, f"model {model_id} is the active model: activate another before archiving it")
    row.state = "archived"
    return row


def set_scores(s: Session, model_id: str, dataset_id: str, figures: dict) -> None:
    """Record ``epg score``'s figures of a model on a dataset (the dict is replaced, so the JSON column sees it)."""
    row = get(s, model_id)
    row.scores = {**(row.scores or {}), dataset_id: figures}


def ensure_default(sessions: sessionmaker[Session], data_dir: Path, model_path: Path) -> str:
    """At first start: register ``model_path`` (the shipped model) and activate it (reason ``default``) when no
    model was ever active; the active id either way. Safe to call from several processes at once."""
    with sessions() as s:
        if (current := active_id(s)) is not None:
            return current
    card = card_path(model_path)
    if not card.exists():
        raise RegistryError(422, f"the default model {model_path}: no card {card.name}")
    row, _ = register(sessions, data_dir, model_path, read_card(card), name=Path(model_path).stem)
    with sessions.begin() as s:
        if (current := active_id(s)) is not None:  # another process was first
            return current
        activate(s, row.id, "default")
    return row.id
