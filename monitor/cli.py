"""The classifier's ``epg`` commands: ``train``, ``evaluate``, ``score``, ``classify`` (registered by
:mod:`epg.cli`, which owns the parser, the exit codes and the error reporting: a
:class:`sim.params.ParameterError` is exit 2)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from monitor.estimators import ESTIMATORS
from monitor.models import DEFAULT_MODEL
from sim.params import ParameterError
from sim.presets import PRESETS


def add_commands(sub) -> None:
    """Register the classifier's subcommands on ``sub`` (an argparse subparsers action)."""
    _add_train(sub)
    _add_feature_ranges(sub)
    _add_evaluate(sub)
    _add_score(sub)
    _add_classify(sub)
    _add_atlas(sub)
    _add_advise(sub)


def _add_train(sub) -> None:
    p = sub.add_parser("train", help="train the regime classifier on a dataset; write the model and its card",
                       description="Grouped k-fold over contiguous cells of the operating points, then the fit on "
                                   "all trainable windows (clean; 70 and 50 dB in three noise realisations each, "
                                   "every level weighing the same). Writes OUT/NAME.skops and "
                                   "OUT/NAME.card.json.")
    p.add_argument("--dataset", type=Path, required=True, help="dataset folder (dataset.json, manifest, signals)")
    p.add_argument("--out", type=Path, default=Path("models"), help="output folder (models/)")
    p.add_argument("--name", default="default", help="model file stem (default)")
    p.add_argument("--estimator", choices=ESTIMATORS, default=ESTIMATORS[0], help="classifier (lgbm)")
    p.add_argument("--folds", type=int, default=5, help="grouped folds (5)")
    p.add_argument("--cells-per-axis", type=int, default=4, help="cells per varying knob (4)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_train)


def _train(args: argparse.Namespace) -> int:
    from monitor.classifier import make_model, save_model
    from monitor.estimators import make_estimator
    from monitor.model_card import model_card, write_card
    from monitor.training import train

    data = _labelled(args.dataset)
    model = make_model(make_estimator(args.estimator, args.seed), seed=args.seed)
    t0 = time.perf_counter()
    trained = train(model, data, n_folds=args.folds, cells_per_axis=args.cells_per_axis, seed=args.seed)
    metrics = trained.metrics
    w = data.windows[0]
    card = model_card(model, asset=w.asset, fs_hz=w.fs_hz, window_s=w.duration_s, dataset=str(args.dataset),
                      dataset_hash=data.source_hash, metrics=metrics, seed=args.seed,
                      feature_ranges=trained.feature_ranges)
    path = args.out / f"{args.name}.skops"
    save_model(model, path)
    write_card(card, path.with_suffix(".card.json"))
    cv = metrics["cv"]
    print(f"wrote {path} and {path.with_suffix('.card.json').name} ({metrics['windows']} windows, "
          f"{metrics['points']} points, {time.perf_counter() - t0:.0f} s): grouped {cv['folds']}-fold macro-F1 "
          f"{cv['macro_f1_mean']:.3f} ± {cv['macro_f1_std']:.3f}; model hash {card['model_hash'][:16]}")
    return 0


def _add_feature_ranges(sub) -> None:
    p = sub.add_parser("feature-ranges", help="add the training set's feature ranges to a trained model's card",
                       description="For a model trained before cards held them: each feature's 0.5 and 99.5 "
                                   "percentiles over the windows it was trained on (the dataset the card names, at "
                                   "the card's SNR levels, noise draws and seed, through the model's feature step), "
                                   "written into MODEL's card. Refused unless the dataset's hash is the card's "
                                   "dataset_hash, or (--refit, for a regenerated dataset: its description names "
                                   "another code revision) the model fitted again on its windows is the card's "
                                   "model (model_hash): the same training windows.")
    p.add_argument("--model", type=Path, required=True, help="model file (.skops, its .card.json beside it)")
    p.add_argument("--dataset", type=Path, required=True, help="the dataset the model was trained on")
    p.add_argument("--refit", action="store_true",
                   help="when the dataset's hash differs, fit the model again on it (not saved) and accept the "
                        "dataset only if that fit's model_hash is the card's")
    p.add_argument("--unverified", action="store_true",
                   help="write the ranges even when neither check holds (a regenerated dataset whose windows are not "
                        "provably the training set's): the card's feature_ranges then says so (verified: null)")
    p.set_defaults(func=_feature_ranges)


def _feature_ranges(args: argparse.Namespace) -> int:
    import copy

    from monitor.classifier import model_hash
    from monitor.feature_ranges import CARD_KEY
    from monitor.model_card import RANGES_VALIDITY, write_card
    from monitor.serving import card_path
    from monitor.training import fit_head, training_feature_ranges, training_features

    served = served_model(args.model)
    card = served.card
    data = _labelled(args.dataset)
    same_hash = data.source_hash == card.get("dataset_hash")
    if not (same_hash or args.refit or args.unverified):
        raise ParameterError(f"--dataset {args.dataset}: its hash {data.source_hash[:16]} is not the card's "
                             f"dataset_hash {str(card.get('dataset_hash'))[:16]}: not the set the model was trained on "
                             "(a regenerated dataset: --refit checks it by the model it fits)")
    cv = card["metrics"]["cv"]
    levels = [None if s == "clean" else float(s) for s in cv["snr_levels_db"]]
    t0 = time.perf_counter()
    refit = copy.deepcopy(served.model)  # a copy, not a clone: its estimators' parameters exactly as trained
    full, features = training_features(refit, data, snr_levels=levels, noise_draws=int(cv["noise_draws"]),
                                       seed=int(card["seed"]))
    verified, note = "dataset_hash", "the dataset's hash is the card's dataset_hash"
    if not same_hash:
        fit_head(refit, features, full)
        fitted = model_hash(refit)
        if fitted == card["model_hash"]:
            verified, note = "model_hash", (f"the dataset's hash {data.source_hash[:16]} differs from the card's "
                                            f"{str(card.get('dataset_hash'))[:16]}; the model fitted again on it is "
                                            "the card's (model_hash)")
        else:
            mismatch = (f"the dataset's hash {data.source_hash[:16]} is not the card's "
                        f"{str(card.get('dataset_hash'))[:16]} and the model fitted on it has hash {fitted[:16]}, not "
                        f"the card's {card['model_hash'][:16]}")
            if not args.unverified:
                raise ParameterError(f"--dataset {args.dataset}: {mismatch}: not the windows the model was trained on")
            verified, note = None, (f"unverified: {mismatch}; the ranges are this dataset's, not provably the "
                                    "training set's")
    ranges = {**training_feature_ranges(served.model, features), "dataset": str(args.dataset),
              "dataset_hash": data.source_hash, "verified": verified, "note": note}
    validity = list(card.get("validity", []))
    if RANGES_VALIDITY not in validity:
        validity.append(RANGES_VALIDITY)
    write_card({**card, "validity": validity, CARD_KEY: ranges}, card_path(args.model))
    print(f"wrote the feature ranges of {ranges['windows']} usable training windows ({len(features)} in all; "
          f"{time.perf_counter() - t0:.0f} s) into {card_path(args.model)}: {note}")
    return 0


def _labelled(path: Path, record_s: float | None = None):
    from monitor.training import labelled_from_dataset

    try:
        return labelled_from_dataset(path, record_s)
    except (ValueError, OSError) as exc:
        raise ParameterError(f"--dataset {path}: {exc}") from None


def load_settings(settings_class, prefix: str, **overrides):
    """A pydantic-settings class from the environment (its ``prefix*`` variables, ``.env``) and ``overrides``; a
    bad value is bad input (exit 2), each field at fault and what is wrong with it on one line. Shared by the
    commands that read settings (``epg serve``, ``epg monitor``, ``epg replay``)."""
    from pydantic import ValidationError

    try:
        return settings_class(**overrides)
    except ValidationError as exc:
        raise ParameterError(f"{prefix}* settings: " + "; ".join(
            f"{'.'.join(str(x) for x in e['loc'])}: {e['msg']}" for e in exc.errors())) from None


def served_model(path: Path):
    """A ``--model`` argument as a :class:`monitor.serving.ServedModel`; a file that is missing or refused is a
    ParameterError (exit 2). Shared by every command that takes ``--model`` (here and in
    :mod:`monitor.ingest.cli`)."""
    from monitor.serving import load_served

    try:
        return load_served(path)
    except ValueError as exc:
        raise ParameterError(f"--model {path}: {exc}") from None


def model_card_only(path: Path) -> dict:
    """A ``--model`` argument's card alone, for classifying through a service (the card gives the model's rate,
    window and asset; the service holds the model)."""
    from monitor.model_card import read_card
    from monitor.serving import card_path

    card = card_path(path)
    if not card.exists():
        raise ParameterError(f"--model {path}: no card {card.name} (the model's rate, window and asset)")
    return read_card(card)


def _add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="held-out metrics of a model's settings and two baselines per SNR",
                       description="Grouped cross-validation with the model's parameters at SNR clean/70/50/30 "
                                   "dB: macro-F1, confusion matrices, ECE and a reliability plot, the detectability "
                                   "table, and the 0-1 test and visual-rule baselines. Prints markdown; writes "
                                   "evaluation.json, evaluation.md, reliability.png.")
    _scoring_args(p, "output folder (MODEL's folder/evaluation)")
    p.add_argument("--folds", type=int, help="grouped folds (the card's)")
    p.add_argument("--cells-per-axis", type=int, help="cells per varying knob (the card's)")
    p.set_defaults(func=_evaluate)


def _scoring_args(p: argparse.ArgumentParser, out_help: str) -> None:
    """The arguments ``evaluate`` and ``score`` share: a dataset, a model, an output folder, bootstrap draws."""
    p.add_argument("--dataset", type=Path, required=True)
    p.add_argument("--model", type=Path, default=DEFAULT_MODEL,
                   help="model file (.skops, its .card.json beside it; the shipped default model)")
    p.add_argument("--out", type=Path, help=out_help)
    p.add_argument("--bootstrap", type=int, default=200, help="bootstrap draws over operating points (200)")
    p.add_argument("--record-s", type=float, metavar="S",
                   help="score each window's first S seconds (a record of S s; the windows' length by default)")


def _evaluate(args: argparse.Namespace) -> int:
    from monitor.evaluate import evaluate, markdown, write_report

    served = served_model(args.model)
    model, card = served.model, served.card
    cv = card.get("metrics", {}).get("cv", {})
    data = _scored_records(args, None)  # refitted per fold: any record length
    report = evaluate(model, data, n_folds=args.folds or cv.get("folds", 5),
                      cells_per_axis=args.cells_per_axis or cv.get("cells_per_axis", 4),
                      seed=card.get("seed", 0), n_boot=args.bootstrap)
    out = args.out or args.model.parent / ("evaluation" if args.record_s is None else f"evaluation-{args.record_s:g}s")
    paths = write_report(report, out)
    print(markdown(report))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _scored_records(args: argparse.Namespace, card: dict | None):
    """The dataset's trainable windows, each read as its first ``--record-s`` if given. With the ``card`` of the
    fitted model that will score them as it is: at its sample rate, and at least its window length (a longer
    record is what the feature step averages over; a shorter one it was never trained on); ParameterError (exit 2)
    otherwise."""
    data = _labelled(args.dataset, args.record_s)
    if not data.windows:
        raise ParameterError(f"--dataset {args.dataset}: no trainable windows")
    w = data.windows[0]
    if card is not None and (w.fs_hz != card["sample_rate_hz"] or w.duration_s < card["window_s"]):
        raise ParameterError(f"--dataset {args.dataset}: records of {w.duration_s:g} s at {w.fs_hz:g} Hz; the model "
                             f"takes {card['window_s']:g} s at {card['sample_rate_hz']:g} Hz (or a longer record)")
    return data


def _add_score(sub) -> None:
    p = sub.add_parser("score", help="a trained model's metrics on another dataset (nothing refitted)",
                       description="The model as trained, on every trainable window of DATASET at SNR clean/70/50/30 "
                                   "dB: macro-F1, chaotic-vs-regular F1, coverage, accuracy, ECE, confusion. For a "
                                   "dataset the model never saw (another seed): the check of a configuration chosen "
                                   "on epg evaluate's cross-validation. Prints markdown; writes score.json.")
    _scoring_args(p, "output folder (MODEL's folder/score-DATASET's name)")
    p.set_defaults(func=_score)


def _score(args: argparse.Namespace) -> int:
    from monitor.evaluate import score, score_markdown, write_score

    served = served_model(args.model)
    model, card = served.model, served.card
    data = _scored_records(args, card)
    report = score(model, data, seed=card.get("seed", 0), n_boot=args.bootstrap)
    suffix = "" if args.record_s is None else f"-{args.record_s:g}s"
    paths = write_score(report, args.out or args.model.parent / f"score-{args.dataset.resolve().name}{suffix}")
    print(score_markdown(report))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _add_classify(sub) -> None:
    p = sub.add_parser("classify", help="classify one recorded window, here or through an epg serve",
                       description="Label (periodic, quasi_periodic, chaotic or unknown), probabilities, period n "
                                   "where the evidence allows, and the quality verdict of a recording (.npy, .csv, "
                                   ".wav: 1, 3 or 6 columns; or an epg simulate run folder). With --service, the "
                                   "window goes to that epg serve and its answer is printed the same way.")
    p.add_argument("window", type=Path, help="recording file or run folder")
    p.add_argument("--model", type=Path, default=DEFAULT_MODEL,
                   help="model file (.skops, its .card.json beside it; the shipped default model); with --service "
                        "only its card is read, for the asset")
    p.add_argument("--fs", type=float, metavar="HZ", help="sample rate, if the file does not say")
    p.add_argument("--preset", choices=sorted(PRESETS), help="take the asset from this preset (default: the card's)")
    p.add_argument("--service", metavar="URL", help="classify through the epg serve at URL (http://host:port)")
    p.add_argument("--dump-request", type=Path, metavar="FILE",
                   help="also write the request body for POST /v1/classify to FILE (FILE.json: the JSON body, "
                        "else the binary one) and print the curl command that sends it")
    p.add_argument("--record-s", metavar="S",
                   help="seconds of the recording to classify from its start, or 'all' (up to 64 s); the model's "
                        "window by default. The feature step reads a longer record's lines from its whole transform "
                        "and its floors from segments of the model's window; the answer says what it used")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_classify)


def _classify(args: argparse.Namespace) -> int:
    import json

    from monitor.recording import read_signals
    from monitor.serving import answer, format_answer
    from monitor.window import Window
    from sim.asset import Asset
    from sim.presets import get_preset

    if args.fs is not None and not args.fs > 0:
        raise ParameterError(f"--fs must be a positive sample rate, got {args.fs}")
    if args.service:
        if args.record_s is not None:
            raise ParameterError("--record-s: the service classifies its model's window; give --record-s without "
                                 "--service")
        served, card = None, model_card_only(args.model)
    else:
        served = served_model(args.model)
        card = served.card
    asset = Asset.from_preset(get_preset(args.preset)) if args.preset else Asset.from_dict(card["asset"])
    try:
        current, voltage, fs = read_signals(args.window, args.fs)
        t0 = time.perf_counter()  # the latency from here, as the service's from its request's arrival
        recorded = Window(current, voltage, fs, asset)
        window = None if served is None else served.window(current, voltage, fs, asset, _record_s(args, served))
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    if args.dump_request:
        _dump_request(recorded, args.dump_request, args.service or "http://127.0.0.1:8000")
    if served is None:  # the service cuts the model's window, the one its card (read for the asset) names
        result = {**_remote(args.service, recorded), "record_s": float(card["window_s"]),
                  "recording_s": recorded.duration_s}
    else:
        result = {**answer(served, window, t0), "record_s": window.duration_s, "recording_s": recorded.duration_s}
    print(json.dumps(result, indent=1) if args.json else format_answer(result))
    if (warning := _not_stationary(args.window)) is not None:
        print(f"warning: {warning}", file=sys.stderr)
    return 0


def _record_s(args: argparse.Namespace, served) -> float:
    """The seconds of the recording to classify: the model's window unless ``--record-s`` asks for more (a
    number of seconds, ``all``: up to MAX_RECORD_S). Not more by default: the shipped model, trained on 1 s
    windows, reads 16 s records at 50 dB a little worse than 1 s ones (docs/long-records.md); ServedModel.window
    refuses a record under the model's window."""
    from monitor.recording import MAX_RECORD_S

    if args.record_s is None:
        return served.window_s
    if args.record_s == "all":
        return max(MAX_RECORD_S, served.window_s)
    try:
        return float(args.record_s)
    except ValueError:
        raise ParameterError(f"--record-s {args.record_s!r}: give seconds or 'all'") from None


def _not_stationary(path: Path) -> str | None:
    """What an ``epg simulate`` run folder's meta.json says when its record was not stationary (the labeller's
    block check): the answer then describes a transient the labeller would have discarded."""
    import json

    meta = path / "meta.json"
    if not meta.is_file():
        return None
    try:
        found = json.loads(meta.read_text()).get("stationarity") or {}
    except (OSError, ValueError, AttributeError):  # unreadable, not JSON, not an object: no word on stationarity
        return None
    if found.get("stationary") is not False:
        return None
    return (f"{meta} says the record is not stationary (block verdict {found.get('block_verdict')}): the answer may "
            "describe a transient; simulate with a longer --transient")


def _remote(url: str, window) -> dict:
    from monitor.remote import RemoteClassifier, RemoteError

    try:
        with RemoteClassifier(url) as client:
            return client.classify(window)
    except RemoteError as exc:
        raise ParameterError(f"--service: {exc}") from None


def _dump_request(window, path: Path, url: str) -> None:
    """Write ``window`` as a request body (JSON for a .json FILE, else binary) and print the curl that sends it."""
    import shlex
    import sys
    from urllib.parse import urlencode

    from monitor.wire import BINARY_TYPE, JSON_TYPE, encode_binary, encode_json

    if path.suffix.lower() == ".json":
        body, query, kind = encode_json(window), "", JSON_TYPE
    else:
        body, params = encode_binary(window)
        query, kind = "?" + urlencode(params), BINARY_TYPE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(body)
    print(f"wrote {path} ({len(body)} bytes); send it with:\n  curl -sS -X POST -H 'Content-Type: {kind}' "
          f"--data-binary @{shlex.quote(str(path))} {shlex.quote(url.rstrip('/') + '/v1/classify' + query)}",
          file=sys.stderr)


def _add_atlas(sub) -> None:
    from monitor.atlas import ATLAS_KNOBS, DEFAULT_ATLAS, DEFAULT_OPTIONS
    from sim.cli.options import add_scheduler_flag

    p = sub.add_parser("atlas", help="the operating-window atlas: regimes over current, voltage, temperature, wear",
                       description="Label every point of a coarse grid over the paper's current I2', the line "
                                   "voltage, the temperature rise and the wear (independent points, resumable: "
                                   "rerun the same command) and write OUT/atlas.parquet with the preset's hash. "
                                   "The shipped atlas is this command's default; a changed preset is one rerun.")
    p.add_argument("--out", type=Path, default=DEFAULT_ATLAS.parent, help="output folder (the shipped atlas's)")
    p.add_argument("--work", type=Path, help="the points, kept for a resume (OUT/work)")
    p.add_argument("--axes", metavar="KNOB=V1:V2:...|KNOB=LO..HI/N,...",
                   help=f"grid values of any of {', '.join(ATLAS_KNOBS)} (the shipped grid otherwise)")
    p.add_argument("--preset", choices=sorted(PRESETS), default=None, help="parameter preset (the default preset)")
    p.add_argument("--section-points", type=int, default=DEFAULT_OPTIONS.section_points,
                   help=f"section points labelled per point ({DEFAULT_OPTIONS.section_points})")
    p.add_argument("--lyapunov-returns", type=int, default=DEFAULT_OPTIONS.lyapunov_returns,
                   help=f"returns for the section-map exponent; 0 skips it ({DEFAULT_OPTIONS.lyapunov_returns})")
    p.add_argument("--workers", type=int, default=2, help="processes (2: one per core)")
    add_scheduler_flag(p, "the atlas's points")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_atlas)


def _atlas(args: argparse.Namespace) -> int:
    from collections import Counter

    from monitor.atlas import Atlas, build, parse_axes
    from sim.cli.options import sweep_progress
    from sim.labels import LabelOptions
    from sim.presets import DEFAULT_PRESET

    axes = parse_axes(args.axes)
    options = LabelOptions(section_points=args.section_points, lyapunov_returns=args.lyapunov_returns)
    bar, update = sweep_progress(args.quiet)
    t0 = time.perf_counter()
    path = build(args.out, preset=args.preset or DEFAULT_PRESET, axes=axes, options=options, workers=args.workers,
                 scheduler=args.scheduler, work=args.work, progress=update)
    bar.close()
    atlas = Atlas.load(path)
    counts = Counter(atlas.labels.flat)
    print(f"wrote {path} ({atlas.labels.size} points, {atlas.meta['computed_this_run']} computed in "
          f"{time.perf_counter() - t0:.1f} s this run; preset {atlas.meta['preset']} "
          f"{atlas.meta['preset_sha256'][:12]}): " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    return 0


def _phase_currents(text: str) -> tuple[float, ...]:
    """``--stator-current``: one RMS value or three (per phase), comma separated."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"give one RMS current or three (A,A,A), got {text!r}") from None
    if len(values) not in (1, 3):
        raise argparse.ArgumentTypeError(f"give one RMS current or three (A,A,A), got {len(values)} values")
    return values


def _add_advise(sub) -> None:
    from monitor.atlas import DEFAULT_ATLAS

    p = sub.add_parser("advise", help="expected regime, nearest boundaries and the periodic window from meter readings",
                       description="From the ammeter's and the voltmeter's readings, the gear temperature rise and "
                                   "an estimated wear: the regime the atlas expects, the nearest regime boundary "
                                   "along each knob and the operating window that keeps the gear periodic, in the "
                                   "paper's I2' and in stator current. Outside the atlas: outside the model's range.")
    load = p.add_mutually_exclusive_group(required=True)
    load.add_argument("--stator-current", type=_phase_currents, metavar="A[,A,A]",
                      help="the stator RMS current, one value or per phase (mapped to I2' by the T-circuit)")
    load.add_argument("--current", type=float, metavar="A", help="the paper's knob I2' itself (as in epg simulate)")
    p.add_argument("--voltage", type=float, metavar="V", help="line-line RMS voltage (the motor's rated voltage)")
    p.add_argument("--temperature-rise", type=float, required=True, metavar="C", help="gear temperature rise, °C")
    p.add_argument("--wear", type=float, required=True, metavar="UM", help="estimated tooth wear depth, µm")
    p.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="the machine (the atlas's preset; another must have its own atlas)")
    p.add_argument("--atlas", type=Path, default=DEFAULT_ATLAS, help="atlas.parquet (the shipped atlas)")
    p.add_argument("--json", action="store_true", help="the advice as JSON")
    p.set_defaults(func=_advise)


def _advise(args: argparse.Namespace) -> int:
    import json

    from monitor.advice import Readings, advise
    from monitor.atlas import Atlas
    from sim.asset import Asset
    from sim.presets import get_preset

    atlas = Atlas.load(args.atlas)
    preset = get_preset(args.preset or atlas.meta["preset"])
    atlas.check_preset(preset)
    readings = Readings(voltage_v=preset.motor.rated_voltage_v if args.voltage is None else args.voltage,
                        temperature_rise_c=args.temperature_rise, wear_um=args.wear,
                        stator_current_a=args.stator_current or (), current_a=args.current)
    advice = advise(atlas, Asset.from_preset(preset), readings)
    if args.json:
        print(json.dumps(advice.to_dict(), indent=2))
    else:
        print("\n".join(advice.to_dict()["summary"].split("; ")))
    return 0
