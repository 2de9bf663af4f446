"""Issue 20's table at the fit's coarse settings (printed, no assertions): agree / partly / disagree under the strict
rule of :mod:`sim.paper` for today's ``paper`` preset and for a study's best trial, on the fitted knobs (in-sample)
and on the held-out ones, from the same coarse sweeps the study scores (``sim.fit.sweep_knobs``: 11 values a knob,
both continued branches, the labeller with a 200-return exponent). The sweeps land beside the study's own points
(resumable; a preset already swept is read back).

Run: python bench/fit_table.py STUDY.db [--workers 2]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sim.fit import STUDY_NAME, assess, best_trial, candidate, fit_knobs, sweep_knobs
from sim.presets import get_preset


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{args.study}")
    spec = study.user_attrs["spec"]
    held = tuple(spec["holdout"])
    fitted = fit_knobs(held)
    best = best_trial(study)
    finished = sum(t.state.name == "COMPLETE" for t in study.trials)
    print(f"study {args.study}: {finished} complete trials, seed {spec['seed']}, fitted on {', '.join(fitted)}, "
          f"held out {', '.join(held) or 'nothing'}; best trial {best.number}: "
          + ", ".join(f"{k} {v:.4g}" for k, v in sorted(best.params.items())))
    folder = args.study.with_suffix("") / "points"
    print("preset | claims | agree | partly | disagree | points | weakest marker dB")
    for name, preset in (("paper (today)", get_preset("paper")), (f"best trial {best.number}", candidate(best.params))):
        for part, knobs in (("in-sample", fitted), ("held out", held)):
            if not knobs:
                continue
            r = assess(sweep_knobs(preset, knobs, folder, points=spec["points"], workers=args.workers))
            n = r["agree"] + r["partly"] + r["disagree"]
            weakest = "-" if r["weakest_db"] is None else f"{r['weakest_db']:.1f}"
            print(f"{name} {part} | {n} | {r['agree']} | {r['partly']} | {r['disagree']} | {r['points']:g} | {weakest}")
            for v in r["verdicts"]:
                print(f"    {v['verdict']:<8} {v['claim']} ({v['branch']}: {v['reason']})")


if __name__ == "__main__":
    main()
