"""rlbook.course without Sphinx: the student transformation, its errors, the
command line's errors and the chapter headers the front page reads."""

import json
import time
from pathlib import Path

import nbformat
import pytest

from rlbook.course import (
    build_site,
    chapter_info,
    check_cell_indices,
    main,
    notebook_findings,
    student_page,
    student_version,
)

ROOT = Path(__file__).parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))


def _exercise_nb(solution_source, check="checks.check_f(f)\n"):
    nb = nbformat.v4.new_notebook()
    sol = nbformat.v4.new_code_cell(solution_source, execution_count=1)
    sol.metadata["tags"] = ["solution"]
    sol.outputs = [nbformat.v4.new_output("stream", name="stdout", text="42\n")]
    chk = nbformat.v4.new_code_cell(check, execution_count=2)
    chk.outputs = [nbformat.v4.new_output("stream", name="stdout", text="passed\n")]
    plain = nbformat.v4.new_code_cell("print(3)", execution_count=3)
    plain.outputs = [nbformat.v4.new_output("stream", name="stdout", text="3\n")]
    nb.cells = [nbformat.v4.new_markdown_cell("# T"), sol, chk, plain]
    nb.metadata["widgets"] = {"state": {}}
    return nb


SOLVED = "def f(x):\n    ### BEGIN SOLUTION\n    return 42 * x\n    ### END SOLUTION\n"


def test_student_version_stubs_solutions_and_clears_outputs():
    nb = _exercise_nb(SOLVED)
    student = student_version(nb, "01_x.ipynb")
    src = student["cells"][1]["source"]
    assert src.startswith("def f") and "42" not in src
    assert "    raise NotImplementedError" in src
    assert all(c.get("outputs", []) == [] for c in student["cells"])
    assert "widgets" not in student["metadata"]
    assert nb.cells[1].outputs, "the course notebook itself is untouched"


def test_student_page_keeps_outputs_except_solution_and_check_cells():
    page = student_page(_exercise_nb(SOLVED), "01_x.ipynb")
    assert page["cells"][1]["outputs"] == [] and page["cells"][2]["outputs"] == []
    assert page["cells"][3]["outputs"][0]["text"] == "3\n"
    assert "raise NotImplementedError" in page["cells"][1]["source"]


def test_check_cells_are_after_solutions_or_call_a_checker():
    nb = _exercise_nb(SOLVED, check="x = 1")
    nb.cells.append(nbformat.v4.new_code_cell("checks.check_g(g)"))
    assert check_cell_indices(nb.cells) == {2, 4}


@pytest.mark.parametrize(
    "source, match",
    [
        ("def f(x):\n    return 42\n", "cell 1: tagged solution but has no"),
        ("x = 1\n### END SOLUTION\n", "cell 1: '### END SOLUTION' without"),
        ("### BEGIN SOLUTION\nx = 1\n", "cell 1: a solution region is not closed"),
        (
            "### BEGIN SOLUTION\n### BEGIN SOLUTION\nx\n### END SOLUTION\n"
            "### END SOLUTION\n",
            "cell 1: '### BEGIN SOLUTION' inside another",
        ),
    ],
    ids=["no-markers", "end-without-begin", "unclosed", "nested"],
)
def test_broken_solution_markers_are_errors(source, match):
    nb = _exercise_nb(source)
    for make in (student_version, student_page):
        with pytest.raises(ValueError, match="03_ch.ipynb " + match):
            make(nb, "03_ch.ipynb")


def test_markers_outside_a_solution_cell_are_an_error():
    nb = _exercise_nb(SOLVED)
    nb.cells[3].source = "### BEGIN SOLUTION\nx = 1\n### END SOLUTION\n"
    with pytest.raises(ValueError, match="cell 3: has solution markers but is not"):
        student_version(nb, "n.ipynb")


def test_two_regions_in_one_cell():
    src = (
        SOLVED
        + "def g():\n    ### BEGIN SOLUTION\n    return 7\n    ### END SOLUTION\n"
    )
    out = student_version(_exercise_nb(src))["cells"][1]["source"]
    assert out.count("raise NotImplementedError") == 2 and "7" not in out


def _bad_notebook(tmp_path):
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_code_cell("print(1)", execution_count=2),
        nbformat.v4.new_code_cell("x = 1", execution_count=None),
        nbformat.v4.new_code_cell("### BEGIN SOLUTION\nx = 2\n", execution_count=3),
        nbformat.v4.new_code_cell("x = 3\n### END SOLUTION\n", execution_count=4),
    ]
    nb.cells[0].outputs = [
        nbformat.v4.new_output("stream", name="stderr", text="warning in /tmp/x.py\n"),
        nbformat.v4.new_output("error", ename="ValueError", evalue="", traceback=[]),
        nbformat.v4.new_output(
            "execute_result", data={"text/plain": "<obj at 0x7f00deadbeef>"}
        ),
    ]
    nb.cells[1].metadata["tags"] = ["solutoin"]
    nb.cells[3].metadata["tags"] = ["solution"]
    path = tmp_path / "99_bad.ipynb"
    nbformat.write(nb, path)
    return path


def test_findings_catch_every_problem(tmp_path):
    found = "\n".join(notebook_findings(_bad_notebook(tmp_path)))
    for expected in [
        "first cell must be a Markdown",
        "not executed",
        "execution counts",
        "unknown tags ['solutoin']",
        "stored error ValueError",
        "stderr output",
        "absolute path",
        "memory address",
        "cell 2: has ### BEGIN SOLUTION but is not tagged solution",
        "cell 3: '### END SOLUTION' without a '### BEGIN SOLUTION'",
    ]:
        assert expected in found


@pytest.mark.parametrize(
    "prose, output, leaks",
    [
        ("Write `f` so that it does `return 42 * x`.", "3\n", True),
        ("Write `f`.", "return 42 * x\n", True),  # in a kept output
        ("Write `f`: multiply $x$ by 42.", "3\n", False),
    ],
)
def test_findings_reject_a_solution_line_the_student_sees(
    tmp_path, prose, output, leaks
):
    nb = _exercise_nb(SOLVED)
    nb.cells.insert(1, nbformat.v4.new_markdown_cell(prose))
    nb.cells[4].outputs[0]["text"] = output
    nbformat.write(nb, tmp_path / "01_x.ipynb")
    found = [f for f in notebook_findings(tmp_path / "01_x.ipynb") if "solution" in f]
    expected = "shows the solution line 'return 42 * x' of cell 2"
    assert (found != [] and expected in found[0]) is leaks, found
    # the check cell's output is hidden from students: no finding there
    nb.cells[1].source, nb.cells[4].outputs[0]["text"] = "Write `f`.", "3\n"
    nb.cells[3].outputs[0]["text"] = "return 42 * x\n"
    nbformat.write(nb, tmp_path / "01_x.ipynb")
    assert [f for f in notebook_findings(tmp_path / "01_x.ipynb") if "line" in f] == []


def test_findings_of_a_file_that_is_not_a_notebook(tmp_path):
    bad = tmp_path / "01_x.ipynb"
    bad.write_text("{not json", encoding="utf-8")
    assert "01_x.ipynb: not a readable notebook" in notebook_findings(bad)[0]


def test_check_command_exit_status(tmp_path, capsys):
    assert main(["check", "--notebooks", str(ROOT / "notebooks")]) == 0
    _bad_notebook(tmp_path)
    assert main(["check", "--notebooks", str(tmp_path)]) == 1
    assert "findings in 1 notebooks" in capsys.readouterr().out


def test_check_of_a_missing_folder_fails_clearly(capsys):
    assert main(["check", "--notebooks", "/nonexistent"]) == 2
    assert (
        "error: --notebooks: '/nonexistent' is not a folder" in capsys.readouterr().err
    )


def test_check_of_a_folder_without_notebooks_fails(tmp_path, capsys):
    assert main(["check", "--notebooks", str(tmp_path)]) == 2
    assert "--notebooks: no *.ipynb files in" in capsys.readouterr().err


def test_build_refuses_a_folder_that_is_not_a_build(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    before = sorted(p.name for p in ROOT.iterdir())
    assert main(["build", "--out", "."]) == 2
    err = capsys.readouterr().err
    assert "error: --out: '.' holds other files and is not a previous build" in err
    assert sorted(p.name for p in ROOT.iterdir()) == before
    with pytest.raises(ValueError, match="holds other files"):
        build_site(ROOT / "notebooks", ROOT / "rlbook")


def test_build_refuses_an_output_path_that_is_a_file(tmp_path):
    target = tmp_path / "site.html"
    target.write_text("x", encoding="utf-8")
    with pytest.raises(ValueError, match="site.html' is a file, not a folder"):
        build_site(ROOT / "notebooks", target)
    assert target.read_text(encoding="utf-8") == "x"


def test_build_errors_before_sphinx_runs(tmp_path):
    chapters = tmp_path / "nb"
    chapters.mkdir()
    no_chapters = r"notebooks: no \[0-9\]\[0-9\]_\*.ipynb files"
    with pytest.raises(ValueError, match=no_chapters):
        build_site(chapters, tmp_path / "out")
    with pytest.raises(ValueError, match="is not a folder"):
        build_site(tmp_path / "missing", tmp_path / "out")
    (chapters / "01_broken.ipynb").write_text('{"cells": [', encoding="utf-8")
    with pytest.raises(ValueError, match="01_broken.ipynb is not a readable notebook"):
        build_site(chapters, tmp_path / "out")
    nbformat.write(_exercise_nb("x = 1\n"), chapters / "01_broken.ipynb")
    with pytest.raises(ValueError, match="01_broken.ipynb cell 1: tagged solution"):
        build_site(chapters, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_check_of_an_unparseable_notebook_is_an_error(tmp_path, capsys):
    (tmp_path / "01_x.ipynb").write_text("{not json", encoding="utf-8")
    assert main(["check", "--notebooks", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error: 01_x.ipynb: not a readable notebook" in err[0]


def test_build_refuses_an_unwritable_output_at_once(capsys):
    start = time.perf_counter()
    assert main(["build", "--out", "/proc/rlbook-site", "--no-pdf"]) == 2
    assert time.perf_counter() - start < 5  # before reading or rendering anything
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --out: cannot write in '/proc'")


@pytest.mark.parametrize("inside", ["notebooks/_site", "data/site", "notebooks"])
def test_build_refuses_an_output_inside_notebooks_or_data(inside, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert main(["build", "--out", inside]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out: ") and err.count("\n") == 1
    assert not (ROOT / inside).exists() or inside == "notebooks"


def test_sphinx_failure_is_one_line(tmp_path):
    from rlbook.course.site import _sphinx

    (tmp_path / "conf.py").write_text("raise ValueError('broken conf')\n")
    (tmp_path / "index.md").write_text("# x\n")
    with pytest.raises(RuntimeError) as err:
        _sphinx(tmp_path, tmp_path / "out", tmp_path / "doctrees")
    assert str(err.value).startswith("Sphinx failed: ")
    assert "\n" not in str(err.value) and "broken conf" in str(err.value)


def test_interrupt_prints_one_line(monkeypatch, capsys):
    import rlbook.course as cli

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_site", interrupted)
    assert main(["build", "--out", "x"]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted" in err


def test_help_gives_defaults(capsys):
    for command in ("build", "check"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert "(default: notebooks)" in out
    with pytest.raises(SystemExit):
        main(["build", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "(default: _build)" in out and "parent folders are created" in out


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_front_page_reads_every_chapter_header(path):
    info = chapter_info(json.loads(path.read_text(encoding="utf-8")))
    assert info["title"].startswith("Chapter ")
    assert info["summary"].startswith("You can ") and len(info["summary"]) < 260
    assert info["runtime"].startswith("Runs in about ")


def test_widget_outputs_without_a_recipe_show_their_saved_figure():
    import base64

    from rlbook.course.book_widgets import static_widget_outputs

    png = b"\x89PNG fake"
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("explorer", execution_count=1)
    view = {"version_major": 2, "version_minor": 0, "model_id": "box"}
    cell.outputs = [
        nbformat.v4.new_output(
            "execute_result",
            data={
                "application/vnd.jupyter.widget-view+json": view,
                "text/plain": "x(a=1)",
            },
        ),
        nbformat.v4.new_output(
            "execute_result",
            data={
                "application/vnd.jupyter.widget-view+json": {**view, "model_id": "?"},
                "text/plain": "w",
            },
        ),
    ]
    nb.cells = [cell]

    def model(name, **state):
        return {"model_name": name, "state": state}

    image = model("ImageModel", format="png")
    image["buffers"] = [
        {
            "encoding": "base64",
            "path": ["value"],
            "data": base64.b64encode(png).decode(),
        }
    ]
    nb.metadata["widgets"] = {
        "application/vnd.jupyter.widget-state+json": {
            "state": {
                "box": model(
                    "VBoxModel", children=["IPY_MODEL_s", "IPY_MODEL_i", "IPY_MODEL_h"]
                ),
                "s": model("FloatSliderModel", description="a", value=1.0),
                "i": image,
                "h": model("HTMLModel", value="G = 1.000"),
            }
        }
    }
    assert static_widget_outputs(nb) == 2
    first, second = (o["data"] for o in nb.cells[0].outputs)
    assert set(first) == {"text/html", "text/plain"} and "widgets" not in nb.metadata
    assert base64.b64encode(png).decode() in first["text/html"]
    assert "G = 1.000" in first["text/html"]
    assert "a = 1.00; interactive in JupyterLab" in first["text/html"]
    assert "interactive in JupyterLab" in second["text/html"]
