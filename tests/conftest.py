import os

# One BLAS thread per process, set before numpy loads here, in pytest-xdist's
# workers and in the notebook kernels (they inherit the environment). The run
# already keeps both cores busy with its two workers; OpenBLAS's own threads on
# top of them only wait for each other (tests/test_ppo.py alone, on an idle
# machine, spent 51 s of CPU with them and 30 s with one).
# The results are the same: the stored notebook outputs pass either way.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import shutil  # noqa: E402
import tempfile  # noqa: E402

from _book import SHARED  # noqa: E402


def _runs_tests(config) -> bool:
    """False in pytest-xdist's main process, which only hands the tests out."""
    return hasattr(config, "workerinput") or not getattr(
        config.option, "numprocesses", None
    )


def pytest_configure(config):
    """The run's shared folder (``_book.shared_folder``): made by the main process
    before pytest-xdist starts its workers, which inherit its name. In the
    processes that run tests: matplotlib without a screen and Hypothesis's profile
    (imported there only, so that the main process starts the workers sooner)."""
    if _runs_tests(config):
        import matplotlib
        from hypothesis import settings

        # tests draw figures without a screen; notebooks keep inline
        matplotlib.use("Agg")
        # Property tests draw the same examples on every run, so a result never
        # depends on luck; HYPOTHESIS_PROFILE=explore draws fresh random examples.
        settings.register_profile("default", derandomize=True, database=None)
        settings.register_profile("explore", derandomize=False)
        settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
    if not hasattr(config, "workerinput") and not os.environ.get(SHARED):
        config._rlbook_shared = tempfile.mkdtemp(prefix="rlbook-tests-")
        os.environ[SHARED] = config._rlbook_shared


def pytest_unconfigure(config):
    folder = getattr(config, "_rlbook_shared", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
        del os.environ[SHARED]


#: The files that take longest, in the order the run starts them. With
#: pytest-xdist's ``--dist loadfile --no-loadscope-reorder`` (pyproject.toml) each
#: file is one unit of work and the workers take the units in collection order, so
#: long files first leaves short ones to even out the end. The first two build the
#: book at the same time (the shared build and the determinism test's own).
#: A file not listed runs all the same, after these (a path ending in "/" stands for
#: every file under it).
SLOW_FIRST = (
    "tests/test_course_site.py",
    "tests/test_course_build_twice.py",
    "tests/test_course_student_flow.py",
    "tests/test_ppo.py",
    "tests/test_site_browser.py",
    "tests/test_pdf_print.py",
    "notebooks/",
    "tests/test_pg.py",
    "tests/test_plots_widgets.py",
    "tests/test_exporters.py",
    "tests/test_tabular.py",
    "tests/test_lab_state.py",
    "tests/test_course_workbook.py",
    "tests/test_experiments.py",
)


def pytest_collection_modifyitems(items):
    """Runs the files of :data:`SLOW_FIRST` first, in that order (a stable sort:
    within a file, and among the other files, the order stays pytest's)."""

    def rank(item):
        path = item.nodeid.split("::")[0]
        return next(
            (i for i, s in enumerate(SLOW_FIRST) if path.startswith(s)), len(SLOW_FIRST)
        )

    items.sort(key=rank)
