"""Long, multi-seed experiments as a command line; results go to ``data/``.

Usage (from the repository root)::

    python -m rlbook.experiments NAME [--seeds 0-31] [--variants a,b] [--workers 2]
                                      [--out-dir data] [--force]
    python -m rlbook.experiments --list

Each experiment is a module of this package that defines ``EXPERIMENT``, an
:class:`Experiment`: a function that runs one seed (of one variant) and returns its
rows, the default seeds and the files it writes. The runner here is shared by all of
them (chapters 4-8), so it is written once:

* the jobs (variant × seed) run in parallel processes; Ctrl-C stops the workers at
  once (:func:`rlbook._parallel.parallel_map`);
* arguments are checked before anything runs (an ``--out-dir`` that is a file fails
  at once, not after an hour of seeds);
* every file is written to a temporary file in the same folder and renamed over the
  target only when complete, so a kill or a full disk never leaves a truncated CSV;
* the committed files in ``data/`` are protected: writing there with other seeds or
  variants than the defaults (``--seeds 0-1``) is refused unless ``--force`` is
  given; use ``--out-dir`` to write elsewhere.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from rlbook._parallel import parallel_map

__all__ = [
    "EXPERIMENTS",
    "SUMMARY_COLUMNS",
    "Experiment",
    "main",
    "parse_seeds",
    "solved_per_variant",
    "write_csv_atomic",
]

DEFAULT_OUT_DIR = Path("data")

#: columns of a learner experiment's summary file (``dqn_summary.csv``,
#: ``pg_summary.csv``): one row per variant and seed, read by chapter 8
SUMMARY_COLUMNS = (
    "variant",
    "seed",
    "env_steps",
    "episodes",
    "wall_s",
    "eval_return",
    "solved",
    "calibration_ms",
)


@dataclass(frozen=True)
class Experiment:
    """One experiment of the command line.

    Attributes
    ----------
    name : str
        The command (``cs229``, ``dqn`` ...).
    help : str
        One line for ``--help``.
    run : callable
        ``run(seed=..., variant=..., **options) -> dict[str, DataFrame]``: one job's
        rows, keyed by output name (``variant`` is passed only when the experiment
        has variants). Module-level, so worker processes can import it.
    outputs : dict
        Output name -> file name in the output folder (``{"seeds":
        "cs229_seeds.csv"}``); the runner concatenates every job's rows per output
        in job order (variants outer, seeds inner).
    default_seeds : str
        The seeds of the committed files, in :func:`parse_seeds` syntax.
    variants : tuple of str
        Named variants (ablations); empty for none.
    add_options : callable, optional
        ``add_options(parser)`` adds experiment-specific arguments; their values
        are passed to ``run`` by name.
    summary : callable, optional
        ``summary(frames) -> str``: the line printed when done.
    """

    name: str
    help: str
    run: Callable[..., dict[str, pd.DataFrame]]
    outputs: dict[str, str]
    default_seeds: str
    variants: tuple[str, ...] = ()
    add_options: Callable[[argparse.ArgumentParser], None] | None = None
    summary: Callable[[dict[str, pd.DataFrame]], str] | None = None
    option_names: tuple[str, ...] = field(default=(), repr=False)


def solved_per_variant(frames: dict[str, pd.DataFrame]) -> str:
    """The closing line of a learner experiment whose ``summary`` output has
    ``variant`` and ``solved`` columns: ``"dqn: 2/3 solved; mse: 3/3 solved"``."""
    s = frames["summary"]
    return "; ".join(
        f"{v}: {int(g['solved'].sum())}/{len(g)} solved"
        for v, g in s.groupby("variant", sort=False)
    )


def _discover() -> dict[str, Experiment]:
    found = {}
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        exp = getattr(module, "EXPERIMENT", None)
        if isinstance(exp, Experiment):
            found[exp.name] = exp
    return dict(sorted(found.items()))


def parse_seeds(text: str) -> list[int]:
    """``"0-31"`` -> 0..31; ``"1,4,7"`` -> [1, 4, 7]; ranges and lists combine.

    Examples
    --------
    >>> parse_seeds("0-3,7")
    [0, 1, 2, 3, 7]
    """
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                lo, hi = (int(v) for v in part.split("-"))
                if hi < lo:
                    raise ValueError
                seeds.extend(range(lo, hi + 1))
            else:
                seeds.append(int(part))
        except ValueError:
            raise ValueError(
                f"seeds must look like '0-31' or '1,4,7' (non-negative integers), "
                f"got {text!r}"
            ) from None
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct non-negative integers, got {text!r}")
    return seeds


def write_csv_atomic(frame: pd.DataFrame, path: str | Path) -> None:
    """Write ``frame`` to ``path`` as CSV all at once: into a temporary file in the
    same folder, then renamed over ``path``. A crash leaves the old file intact."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as f:
            frame.to_csv(f, index=False, lineterminator="\n")
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a CSV is for everyone
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _job(exp_name: str, options: dict[str, Any], **job: Any) -> dict[str, Any]:
    exp = EXPERIMENTS[exp_name]
    frames = exp.run(**job, **options)
    missing = set(exp.outputs) - set(frames)
    if missing:
        raise ValueError(f"{exp_name}.run returned no rows for {sorted(missing)}")
    return frames


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rlbook.experiments",
        description="Long, multi-seed experiments; results go to data/.",
    )
    sub = parser.add_subparsers(dest="name", required=True)
    for exp in EXPERIMENTS.values():
        p = sub.add_parser(exp.name, help=exp.help, description=exp.help)
        p.add_argument("--seeds", default=exp.default_seeds, help="e.g. 0-31 or 1,4,7")
        if exp.variants:
            p.add_argument(
                "--variants",
                default=",".join(exp.variants),
                help=f"comma-separated subset of {','.join(exp.variants)}",
            )
        p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
        p.add_argument("--out-dir", type=Path, default=DEFAULT_OUT_DIR)
        p.add_argument(
            "--force",
            action="store_true",
            help="allow replacing the committed files in data/ with other seeds",
        )
        if exp.add_options is not None:
            exp.add_options(p)
    return parser


def _check_args(parser: argparse.ArgumentParser, exp: Experiment, args: Any) -> tuple:
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as err:
        parser.error(str(err))
    variants: list[str] = []
    if exp.variants:
        variants = [v.strip() for v in args.variants.split(",") if v.strip()]
        unknown = [v for v in variants if v not in exp.variants]
        if unknown or not variants or len(set(variants)) != len(variants):
            parser.error(
                f"--variants must be distinct names from {','.join(exp.variants)}, "
                f"got {args.variants!r}"
            )
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    out_dir: Path = args.out_dir
    if out_dir.exists() and not out_dir.is_dir():
        parser.error(f"--out-dir {out_dir} is a file, not a folder")
    for fname in exp.outputs.values():
        if (out_dir / fname).is_dir():
            parser.error(f"{out_dir / fname} is a folder; cannot write the CSV there")
    is_default = seeds == parse_seeds(exp.default_seeds) and (
        not exp.variants or variants == list(exp.variants)
    )
    committed = out_dir.resolve() == DEFAULT_OUT_DIR.resolve()
    if committed and not is_default and not args.force:
        parser.error(
            f"--seeds {args.seeds}"
            + (f" --variants {args.variants}" if exp.variants else "")
            + f" differs from the committed {exp.name} results "
            f"(seeds {exp.default_seeds}); writing them to {DEFAULT_OUT_DIR}/ would "
            "replace those files. Pass --out-dir DIR to write elsewhere, or --force."
        )
    return seeds, variants


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    exp = EXPERIMENTS[args.name]
    seeds, variants = _check_args(parser, exp, args)
    options = {k: getattr(args, k) for k in exp.option_names}
    if variants:
        jobs = [{"variant": v, "seed": s} for v in variants for s in seeds]
    else:
        jobs = [{"seed": s} for s in seeds]
    job_fn = _JobFn(exp.name, options)
    results = parallel_map(job_fn, jobs, workers=args.workers)
    frames = {
        key: pd.concat([r[key] for r in results], ignore_index=True)
        for key in exp.outputs
    }
    for key, fname in exp.outputs.items():
        write_csv_atomic(frames[key], args.out_dir / fname)
    written = ", ".join(
        f"{len(frames[k])} rows to {args.out_dir / f}" for k, f in exp.outputs.items()
    )
    extra = f" ({exp.summary(frames)})" if exp.summary is not None else ""
    print(f"wrote {written}{extra}")
    return 0


class _JobFn:
    """A picklable ``job -> frames`` for the worker processes."""

    def __init__(self, name: str, options: dict[str, Any]) -> None:
        self.name, self.options = name, options

    def __call__(self, **job: Any) -> dict[str, Any]:
        return _job(self.name, self.options, **job)


EXPERIMENTS: dict[str, Experiment] = _discover()
