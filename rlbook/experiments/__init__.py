"""Long, multi-seed experiments as a command line; results go to ``data/``.

Usage (from the repository root)::

    python -m rlbook.experiments NAME [--seeds 0-31] [--variants a,b] [--workers 2]
                                      [--out-dir data] [--force]
    python -m rlbook.experiments --list

Each experiment is a module of this package that defines ``EXPERIMENT``, an
:class:`Experiment`: a function that runs one seed (of one variant) and returns its
rows, the default seeds and the files it writes. The runner here is shared by all of
them (chapters 4-9), so it is written once:

* the jobs (variant × seed) run in parallel processes; Ctrl-C stops the workers at
  once (:func:`rlbook._parallel.parallel_map`);
* arguments are checked before anything runs: the seeds (ASCII digits, at most
  :data:`MAX_SEEDS`), the variants, and that ``--out-dir`` is a folder files can be
  written to (not after an hour of seeds);
* the files of one experiment are replaced together or not at all: they are
  written into a staging folder and moved over the old ones under a journal. A
  kill or a full disk never leaves a truncated CSV; a kill between two renames
  leaves a journal that the next run (or :func:`read_csv`) completes
  (:func:`recover`), so no new file stays beside an old one and no temporary
  file outlives the next run; Ctrl-C completes or undoes the swap at once;
* the committed files in the repository's ``data/`` (:data:`DATA_DIR`, however
  ``--out-dir`` names it: ``../data`` from ``notebooks/``, an absolute path) are
  protected: writing there with any option that changes the results (seeds,
  variants, step budgets ...) set to other than its default is refused unless
  ``--force`` is given; use ``--out-dir`` to write elsewhere.

An experiment's own integer options can use :func:`positive_int` as their argparse
``type`` (``--total-steps 0`` is then a usage error).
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

import rlbook
from rlbook._parallel import parallel_map

__all__ = [
    "DATA_DIR",
    "EXPERIMENTS",
    "MAX_SEEDS",
    "SUMMARY_COLUMNS",
    "Experiment",
    "main",
    "parse_seeds",
    "positive_int",
    "read_csv",
    "recover",
    "replace_files",
    "solved_per_variant",
    "write_csv_atomic",
]

DEFAULT_OUT_DIR = Path("data")
#: the repository's own data folder (the committed results), located from the
#: package so that ``--out-dir ../data`` or an absolute path to it is recognised
DATA_DIR = (Path(rlbook.__file__).resolve().parents[1] / "data").resolve()
#: at most this many seeds in one run (a typo such as 0-99999999 fails at once)
MAX_SEEDS = 1000
#: options that change how a run is carried out, not its results
_RUN_OPTIONS = ("workers", "out_dir", "force")

#: columns of a learner experiment's summary file (``dqn_summary.csv``,
#: ``pg_summary.csv``): one row per variant and seed, read by chapter 9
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


def _seed_number(text: str) -> int:
    """A seed written in ASCII digits (no sign, no ``_``, no other script's digits:
    ``int()`` accepts ``'1_000'`` and ``'٣'``)."""
    text = text.strip()
    if not (text.isascii() and text.isdigit()):
        raise ValueError
    return int(text)


def parse_seeds(text: str) -> list[int]:
    """``"0-31"`` -> 0..31; ``"1,4,7"`` -> [1, 4, 7]; ranges and lists combine.

    Seeds are non-negative integers in ASCII digits, distinct, at most
    :data:`MAX_SEEDS` of them.

    Examples
    --------
    >>> parse_seeds("0-3,7")
    [0, 1, 2, 3, 7]
    >>> parse_seeds("0-99999999")
    Traceback (most recent call last):
    ...
    ValueError: seeds '0-99999999' name 100000000 seeds; at most 1000 per run
    """
    bounds: list[tuple[int, int]] = []
    for part in str(text).split(","):
        try:
            lo, _, hi = part.partition("-")
            lo_n = _seed_number(lo)
            hi_n = _seed_number(hi) if _ else lo_n
            if hi_n < lo_n:
                raise ValueError
        except ValueError:
            raise ValueError(
                "seeds must look like '0-31' or '1,4,7' (non-negative integers in "
                f"digits 0-9), got {text!r}"
            ) from None
        bounds.append((lo_n, hi_n))
    count = sum(hi - lo + 1 for lo, hi in bounds)
    if count > MAX_SEEDS:
        raise ValueError(
            f"seeds {text!r} name {count} seeds; at most {MAX_SEEDS} per run"
        )
    seeds = [s for lo, hi in bounds for s in range(lo, hi + 1)]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct non-negative integers, got {text!r}")
    return seeds


def positive_int(text: str) -> int:
    """An argparse ``type`` for counts and budgets: an integer >= 1 in ASCII digits
    (``--total-steps 0`` or ``-5`` is a usage error, not a traceback later).

    >>> positive_int("300")
    300
    >>> positive_int("0")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be an integer >= 1, got '0'
    """
    t = str(text).strip()
    if not (t.isascii() and t.isdigit()) or int(t) < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return int(t)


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


# ------------------------------------------------------- replacing files together
#
# The files of one experiment are replaced together or not at all:
#
# 1. every new file is written into the staging folder ``.NAME.new/`` of out_dir;
# 2. the journal ``.NAME.journal`` (the file names, one a line) is renamed into
#    place: from then on the new files are committed;
# 3. each staged file is renamed over its target; the staging folder and then the
#    journal are removed.
#
# An interrupted run (Ctrl-C, a kill, a crash) leaves at most a staging folder
# without a journal (rolled back: deleted) or a journal (rolled forward: the
# remaining renames are done). :func:`recover` does either; every run calls it on
# its out_dir before anything else, Ctrl-C calls it on the way out, and
# :func:`read_csv` calls it before reading.


def _staging(out_dir: Path, name: str) -> tuple[Path, Path]:
    return out_dir / f".{name}.new", out_dir / f".{name}.journal"


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot sync a folder
        pass
    finally:
        os.close(fd)


def recover(out_dir: str | Path) -> list[str]:
    """Finish or undo every interrupted replacement in ``out_dir``: a journal's
    renames are completed, a staging folder without a journal is deleted, and
    temporary files of :func:`write_csv_atomic` are removed. Returns the names of
    the experiments whose files were completed."""
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        return []
    done = []
    for journal in sorted(out_dir.glob(".*.journal")):
        name = journal.name[1 : -len(".journal")]
        staging, _ = _staging(out_dir, name)
        for fname in journal.read_text(encoding="utf-8").split():
            if (staging / fname).exists():
                os.replace(staging / fname, out_dir / fname)
        _remove_tree(staging)
        journal.unlink()
        done.append(name)
    for staging in out_dir.glob(".*.new"):
        if staging.is_dir():
            _remove_tree(staging)
    for tmp in out_dir.glob(".*.csv.*.tmp"):
        tmp.unlink(missing_ok=True)
    _fsync_dir(out_dir)
    return done


def _remove_tree(folder: Path) -> None:
    if folder.is_dir():
        for p in folder.iterdir():
            p.unlink()
        folder.rmdir()


def replace_files(frames: dict[str, pd.DataFrame], out_dir: Path, name: str) -> None:
    """Write ``frames`` (file name -> rows) into ``out_dir`` as CSV files that
    replace the old ones together or not at all (see the comment above
    :func:`recover`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    recover(out_dir)
    staging, journal = _staging(out_dir, name)
    staging.mkdir()
    committed = False
    try:
        for fname, frame in frames.items():
            write_csv_atomic(frame, staging / fname)
        _fsync_dir(staging)
        with open(staging / "journal", "w", encoding="utf-8") as f:
            f.write("".join(f"{fname}\n" for fname in frames))  # one name a line
            f.flush()
            os.fsync(f.fileno())
        _rename(staging / "journal", journal)  # the commit point
        committed = True
        _fsync_dir(out_dir)
        for fname in frames:
            _rename(staging / fname, out_dir / fname)
        staging.rmdir()
        journal.unlink()
        _fsync_dir(out_dir)
    except BaseException:
        if committed:
            recover(out_dir)  # roll forward
        else:
            _remove_tree(staging)  # roll back
        raise


_rename = os.replace  # one name, so tests can interrupt between the renames


def read_csv(path: str | Path, **kwargs: Any) -> pd.DataFrame:
    """``pandas.read_csv(path)`` after :func:`recover` on its folder, so a run
    killed while replacing its files is completed before anything is read."""
    path = Path(path)
    recover(path.parent)
    return pd.read_csv(path, **kwargs)


# ------------------------------------------------------------- the command line


def _job(exp_name: str, options: dict[str, Any], **job: Any) -> dict[str, Any]:
    exp = EXPERIMENTS[exp_name]
    frames = exp.run(**job, **options)
    missing = set(exp.outputs) - set(frames)
    if missing:
        raise ValueError(f"{exp_name}.run returned no rows for {sorted(missing)}")
    return frames


class _ListAction(argparse.Action):
    """``--list``: print every experiment, its default seeds and files, and exit."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        lines = []
        for exp in EXPERIMENTS.values():
            lines.append(f"{exp.name}: {exp.help}")
            lines.append(f"    default seeds {exp.default_seeds}")
            if exp.variants:
                lines.append(f"    variants {','.join(exp.variants)}")
            lines.append(f"    writes {', '.join(exp.outputs.values())}")
        print("\n".join(lines))
        parser.exit(0)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rlbook.experiments",
        description="Long, multi-seed experiments; results go to data/.",
    )
    parser.add_argument(
        "--list", action=_ListAction, help="list the experiments and exit"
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
        p.add_argument(
            "--workers", type=positive_int, default=min(2, os.cpu_count() or 1)
        )
        p.add_argument("--out-dir", type=Path, default=DEFAULT_OUT_DIR)
        p.add_argument(
            "--force",
            action="store_true",
            help="allow replacing the committed files in data/ with results of "
            "other options than the defaults",
        )
        if exp.add_options is not None:
            exp.add_options(p)
        parser.set_defaults(**{f"_sub_{exp.name}": p})
    return parser


def _is_committed_dir(out_dir: Path) -> bool:
    """Does ``out_dir`` (however written) name the repository's data folder?"""
    try:
        if out_dir.resolve() == DATA_DIR:
            return True
        return out_dir.exists() and DATA_DIR.exists() and out_dir.samefile(DATA_DIR)
    except OSError:
        return False


def _changed_options(sub: argparse.ArgumentParser, args: Any) -> list[str]:
    """The options of ``args`` that differ from the experiment's defaults and
    change its results (every option but --workers, --out-dir and --force), as
    ``--name value`` strings."""
    changed = []
    for action in sub._actions:
        dest = action.dest
        if dest in _RUN_OPTIONS or dest == "help" or not hasattr(args, dest):
            continue
        value, default = getattr(args, dest), action.default
        if isinstance(default, str) and action.type is not None:
            default = action.type(default)  # argparse converts string defaults
        if dest == "seeds":
            value, default = parse_seeds(value), parse_seeds(default)
        elif dest == "variants":
            value = [v.strip() for v in value.split(",") if v.strip()]
            default = default.split(",")
        if value != default:
            flag = action.option_strings[0] if action.option_strings else dest
            changed.append(f"{flag} {getattr(args, dest)}")
    return changed


def _check_writable(parser: argparse.ArgumentParser, out_dir: Path) -> None:
    """Fail now, not after every seed has run, if ``out_dir`` cannot hold files."""
    if out_dir.exists() and not out_dir.is_dir():
        parser.error(f"--out-dir {out_dir} is a file, not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = tempfile.mkdtemp(prefix=".write-check.", dir=out_dir)
        os.rmdir(probe)
    except OSError as err:
        parser.error(
            f"--out-dir {out_dir} is not a folder files can be written to "
            f"({err.strerror or err})"
        )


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
    out_dir: Path = args.out_dir
    for fname in exp.outputs.values():
        if (out_dir / fname).is_dir():
            parser.error(f"{out_dir / fname} is a folder; cannot write the CSV there")
    changed = _changed_options(getattr(args, f"_sub_{exp.name}"), args)
    if changed and _is_committed_dir(out_dir) and not args.force:
        parser.error(
            f"{' '.join(changed)} differs from the options of the committed "
            f"{exp.name} results (the defaults: seeds {exp.default_seeds}); writing "
            f"to {out_dir} would replace those files in the repository's data/. "
            "Pass --out-dir DIR to write elsewhere, or --force."
        )
    _check_writable(parser, out_dir)
    return seeds, variants


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    exp = EXPERIMENTS[args.name]
    seeds, variants = _check_args(parser, exp, args)
    recover(args.out_dir)  # a run killed while replacing its files
    options = {k: getattr(args, k) for k in exp.option_names}
    if variants:
        jobs = [{"variant": v, "seed": s} for v in variants for s in seeds]
    else:
        jobs = [{"seed": s} for s in seeds]
    job_fn = _JobFn(exp.name, options)
    results = parallel_map(job_fn, jobs, workers=args.workers)
    frames = {
        fname: pd.concat([r[key] for r in results], ignore_index=True)
        for key, fname in exp.outputs.items()
    }
    replace_files(frames, args.out_dir, exp.name)
    written = ", ".join(
        f"{len(frame)} rows to {args.out_dir / fname}"
        for fname, frame in frames.items()
    )
    by_key = {key: frames[fname] for key, fname in exp.outputs.items()}
    extra = f" ({exp.summary(by_key)})" if exp.summary is not None else ""
    print(f"wrote {written}{extra}")
    return 0


class _JobFn:
    """A picklable ``job -> frames`` for the worker processes."""

    def __init__(self, name: str, options: dict[str, Any]) -> None:
        self.name, self.options = name, options

    def __call__(self, **job: Any) -> dict[str, Any]:
        return _job(self.name, self.options, **job)


EXPERIMENTS: dict[str, Experiment] = _discover()
