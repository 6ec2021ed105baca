"""Command line: ``python -m sklearn_tpgmr reproduce [reaching] [--data PATH.mat] [--out DIR]``.

``reproduce`` runs one of the paper's experiments (registered in :data:`TASKS`), prints its
tables beside the paper's figures, and writes ``results.json`` and PNG figures to ``--out``.
Inputs and the output folder are checked before any work (one ``error:`` line, exit status 2);
an earlier run's outputs are replaced only with ``--force``, and a run's outputs are written to a
folder of their own and moved into ``--out`` once complete, so an interrupted run leaves the
earlier ones whole.

``fit`` and ``predict`` (in :mod:`sklearn_tpgmr._workflow`) take robot recordings and object
poses to a model file, and a model file and new object poses to replay CSVs.
"""

import argparse
import contextlib
import os
import shutil
import sys
import tempfile
import textwrap
import time
import warnings
from collections import Counter
from pathlib import Path

from . import __version__


def _say(message):
    """Progress and notes go to stderr, so stdout holds only the tables."""
    print(message, file=sys.stderr, flush=True)


def _figures_available():
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


class _InputError(Exception):
    """A bad input found before any work: ``main`` prints ``error: <message>``, exit status 2."""


def _reaching_data(path):
    """The reaching task's data and their description; ``_InputError`` if unusable."""
    from .datasets import load_pbdlib
    from .experiments._run import check_reaching_data

    if path is None:
        return None, "make_reaching(random_state=0), the package's generated reaching task"
    if Path(path).is_dir():
        raise _InputError(
            f"--data: {path} is a directory; the reaching task reads a PbDlib .mat file (a study "
            "directory goes to: reproduce horticulture --data DIR)."
        )
    try:
        data = load_pbdlib(path)
    except (OSError, ValueError) as exc:  # the loader names the file and the problem
        raise _InputError(f"--data: {exc}") from None
    try:
        check_reaching_data(data)
    except ValueError as exc:
        raise _InputError(f"--data: {path}: {exc}") from None
    return data, str(path)


def _reproduce_reaching(args):
    from .experiments import (
        SETTINGS,
        generalisation_text,
        reproduce_reaching,
        results_to_json,
        table_i_text,
        table_ii_text,
    )

    start = time.perf_counter()
    data, source = _reaching_data(args.data)
    print(f"Reaching task (Sena, Michael and Howard, IROS 2019, section V) on {source}.")
    for name, s in SETTINGS.items():
        print(f"  setting {name!r}: {s['description']}")
    print("  Table II, the generalisation tests, Fig. 4 and the figures use 'authors'.\n")

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = reproduce_reaching(
            data, quick=args.quick, n_jobs=args.n_jobs, progress=_say, source=source
        )
    counts = Counter(
        f"{w.category.__name__}: {str(w.message).split('(')[0].strip()}" for w in caught
    )
    for message, n in counts.items():
        _say(f"note: {n} × {message}")

    if results["data"]["reversed_for_grid"]:
        print(
            "The demonstrations start at the fixed frame (PbDlib's Data02 layout): they were "
            "reversed in time for the grid, the generalisation tests and Fig. 4, so that the "
            "fixed frame is the goal as in the paper.\n"
        )
    print(table_i_text(results["table_i"]), end="\n\n")
    print(table_ii_text(results["table_ii"]), end="\n\n")
    print(generalisation_text(results["generalisation"]), end="\n\n")
    alpha = results["alpha_vs_gamma"]
    print(f"Fig. 4: αTP-GMR fitted on all demonstrations chose γ = {alpha['fitted_gamma']:.3f}.\n")
    print("Where and why these figures differ from the paper's:")
    for note in results["differences"]:
        print(textwrap.fill(note, width=100, initial_indent="- ", subsequent_indent="  "))
    print()

    out = Path(args.out)
    lines = []
    with _staged(out) as stage:
        results_to_json(results, stage / "results.json")
        lines.append(f"Results: {out / 'results.json'}")
        if args.no_figures:
            pass
        elif not _figures_available():
            lines.append(
                'Figures skipped: matplotlib is not installed; pip install "sklearn-tpgmr[plot]" '
                '(or pip install ".[plot]" in a checkout) to get them.'
            )
        else:
            from .plotting import save_reaching_figures

            t0 = time.perf_counter()
            _say("[figures] drawing ...")
            paths = save_reaching_figures(results, stage)
            _say(f"[figures] done in {time.perf_counter() - t0:.1f} s")
            for name, caption in _CAPTIONS.items():
                if name in paths:
                    lines.append(f"Figure: {out / paths[name].name}  {caption}")
    print("\n".join(lines))
    _say(f"total {time.perf_counter() - start:.1f} s")
    return 0


_CAPTIONS = {
    "demonstrations": "demonstrations with start (red) and goal (blue) frames, and in each frame",
    "loo_reproductions": "leave-one-out reproductions of every demonstration (Table I)",
    "grid_maps": "extrapolation grid: path length, end-point error, constraint error (Fig. 5)",
    "grid_samples": "a sample of the grid's trajectories per method",
    "generalisation": "rotated goal / start frames (Fig. 6)",
    "alpha_vs_gamma": "frame weights over time for several γ (Fig. 4)",
}


def _horticulture_study(path, quick):
    """The study (simulated without ``path``) and its description; ``_InputError`` if unusable."""
    from .datasets import load_horticulture, make_horticulture

    if path is None:
        n = 12 if quick else 36
        study = make_horticulture(n_participants=n, random_state=0)
        return study, f"make_horticulture(n_participants={n}, random_state=0), a simulated study"
    try:
        study = load_horticulture(path)
    except (OSError, ValueError) as exc:
        raise _InputError(f"--data: {exc}") from None
    except (KeyError, TypeError, IndexError) as exc:
        raise _InputError(
            f"--data: {Path(path) / 'study.json'} is not a study manifest ({exc!r})."
        ) from None
    problem = _unreadable_recording(study.recordings)
    if problem is not None:
        raise _InputError(f"--data: {problem}")
    return study, str(path)


def _reproduce_horticulture(args):
    import json

    from .experiments.horticulture import horticulture_text, run_horticulture

    start = time.perf_counter()
    study, source = _horticulture_study(args.data, args.quick)
    print(f"Horticultural sorting (Sena, Michael and Howard, IROS 2019, section V-C) on {source}.")
    print("The paper's data set was never published; without --data the study is simulated.\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = run_horticulture(study, n_jobs=args.n_jobs, progress=_say)
    for message, n in Counter(
        f"{w.category.__name__}: {str(w.message).split('(')[0].strip()}" for w in caught
    ).items():
        _say(f"note: {n} × {message}")
    print(horticulture_text(results), end="\n\n")
    out = Path(args.out)
    summary = {k: v for k, v in results.items() if k != "errors"}
    summary["errors"] = {m: e.tolist() for m, e in results["errors"].items()}
    summary["source"] = source
    lines = []
    with _staged(out) as stage:
        (stage / "horticulture.json").write_text(json.dumps(summary, indent=1))
        lines.append(f"Results: {out / 'horticulture.json'}")
        if not args.no_figures and _figures_available():
            from .plotting import save_horticulture_figures

            for name, path in save_horticulture_figures(study, results, stage).items():
                lines.append(
                    f"Figure: {out / path.name}  grab error per plant, best / median / worst "
                    f"participant for TP-GMR (Fig. 6) [{name}]"
                )
        elif not args.no_figures:
            lines.append('Figures skipped: pip install "sklearn-tpgmr[plot]" to get them.')
    print("\n".join(lines))
    _say(f"total {time.perf_counter() - start:.1f} s")
    return 0


def _unreadable_recording(recordings):
    """The first recording file the Sawyer reader rejects, as its message; None if all read.

    Read once before the experiment starts, so that a truncated, empty or binary file stops the
    command with the reader's message (which names the file) rather than a traceback midway.
    """
    from .adapters import read_recording

    for participant in recordings:
        for recording in participant:
            source, hand = recording if isinstance(recording, tuple) else (recording, None)
            try:
                read_recording(source, hand_source=hand)
            except (OSError, ValueError, ImportError) as exc:
                return str(exc)
    return None


@contextlib.contextmanager
def _staged(out):
    """A fresh folder inside ``out`` for one run's outputs, moved into ``out`` once all are written.

    An interrupted or failed run (Ctrl-C while drawing the figures, a full disk) removes the
    folder and leaves the previous outputs as they were, never a mix of old and new.
    """
    stage = Path(tempfile.mkdtemp(prefix=".incomplete-", dir=out))
    try:
        yield stage
        for path in sorted(stage.iterdir()):  # everything is written: each rename is atomic
            os.replace(path, out / path.name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


# What each task writes into --out: checked before the run, so nothing is overwritten silently.
_OUTPUTS = {
    "reaching": ["results.json"] + [f"{name}.png" for name in _CAPTIONS],
    "horticulture": ["horticulture.json", "grasp_errors.png"],
}


def _check_out(out, outputs, force):
    """The problem with ``--out`` as one line, or None: checked before any work."""
    if not str(out).strip():
        return "an empty path would write into the current folder; name a folder (or '.')."
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryDirectory(dir=out).cleanup()  # can we write there?
    except OSError as exc:
        return f"{out} cannot be used as the output folder ({exc})."
    existing = [name for name in outputs if (out / name).exists()]
    if existing and not force:
        return (
            f"{out} already holds {', '.join(existing[:3])}{' ...' if len(existing) > 3 else ''} "
            "from an earlier run; pass --force to replace them, or choose another --out."
        )
    return None


def _n_jobs(text):
    """``--n-jobs``: joblib's worker counts (1 serial, N, -1 all cores, -2 all but one); not 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an int, found {text!r}") from None
    if value == 0:
        raise argparse.ArgumentTypeError(
            "0 workers cannot run anything; use 1 (serial), N, or -1 (all cores)"
        )
    return value


# Experiments ``reproduce`` can run: name -> (function of the parsed arguments, help text).
TASKS = {
    "reaching": (_reproduce_reaching, "the reaching task: Tables I and II, Fig. 4-6 (default)"),
    "horticulture": (
        _reproduce_horticulture,
        "the Sawyer sorting study (section V-C): simulated, or --data DIR from make_horticulture",
    ),
}


def build_parser():
    """The argument parser of the ``sklearn-tpgmr`` command."""
    parser = argparse.ArgumentParser(
        prog="sklearn-tpgmr",
        description="Task-parameterised movement learning (TP-GMR, αTP-GMR, mPGMM): reproduce "
        "the experiments of Sena, Michael and Howard, IROS 2019.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="command")
    reproduce = commands.add_parser(
        "reproduce",
        help="run one of the paper's experiments and print its tables beside the paper's",
        description="Run one of the paper's experiments, print its tables beside the paper's, "
        "and write results.json and PNG figures to --out. Tasks: "
        + "; ".join(f"{k}: {v[1]}" for k, v in TASKS.items()),
    )
    reproduce.add_argument(
        "task", nargs="?", default="reaching", choices=sorted(TASKS), help="default: reaching"
    )
    reproduce.add_argument(
        "--data",
        metavar="PATH",
        help="reaching: PbDlib .mat file (Data02.mat reproduces the paper; default "
        "make_reaching); horticulture: a study directory (default: simulated)",
    )
    reproduce.add_argument(
        "--out", metavar="DIR", default="tpgmr-reproduction", help="output folder (created)"
    )
    reproduce.add_argument(
        "--quick",
        action="store_true",
        help="coarser grid (21 × 21 instead of 41 × 41) and fewer γ values",
    )
    reproduce.add_argument(
        "--n-jobs",
        type=_n_jobs,
        default=None,
        metavar="N",
        help="parallel fits through joblib (-1: all cores)",
    )
    reproduce.add_argument("--no-figures", action="store_true", help="tables and JSON only")
    reproduce.add_argument(
        "--force", action="store_true", help="replace the outputs of an earlier run in --out"
    )
    from ._workflow import add_parsers

    add_parsers(commands)
    return parser


def main(argv=None):
    """Entry point of ``python -m sklearn_tpgmr`` and of the ``sklearn-tpgmr`` script."""
    args = build_parser().parse_args(argv)
    if args.command == "reproduce":
        # before any work: an --out that cannot be written, or holds an earlier run's outputs,
        # fails now, not after the run
        problem = _check_out(args.out, _OUTPUTS[args.task], args.force)
        if problem is not None:
            _say(f"error: --out: {problem}")
            return 2
        try:
            return TASKS[args.task][0](args)
        except _InputError as exc:
            _say(f"error: {exc}")
            return 2
    if args.command in ("fit", "predict"):
        from ._workflow import run

        return run(args)
    return 2  # argparse rejects unknown commands before this


if __name__ == "__main__":
    sys.exit(main())
