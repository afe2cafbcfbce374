"""``calcgraph emit``: every target's files, written together or not at all; exit 2 on a bad target
or output directory."""

from __future__ import annotations

import subprocess
import sys

import pytest

from calcgraph import io as cio
from calcgraph.cli import main

FILES = {"c": ["industrial_6dof.h", "industrial_6dof.c"], "python": ["industrial_6dof.py"],
         "numpy": ["industrial_6dof_batch.py"], "text": ["industrial_6dof.txt"]}


def test_emit_every_target(paper_path, tmp_path, capsys):
    argv = ["emit", str(paper_path), "--form", "closed", "-o", str(tmp_path)]
    for t in FILES:
        argv += ["--target", t]
    assert main(argv) == 0
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == sorted(f for fs in FILES.values() for f in fs)
    assert capsys.readouterr().out.split() == [str(tmp_path / f) for fs in FILES.values() for f in fs]
    assert (tmp_path / "industrial_6dof.txt").read_text().startswith("# industrial-6dof")
    assert "void industrial_6dof_tau(" in (tmp_path / "industrial_6dof.c").read_text()


def test_emit_one_target_and_a_repeat(paper_path, tmp_path):
    assert main(["emit", str(paper_path), "--form", "closed", "--target", "python", "--target", "python", "-o", str(tmp_path)]) == 0
    assert [p.name for p in tmp_path.iterdir()] == ["industrial_6dof.py"]


def test_bad_target_exits_2(paper_path, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["emit", str(paper_path), "--form", "closed", "--target", "fortran", "-o", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--target" in err and "fortran" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_target_is_required(paper_path, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["emit", str(paper_path), "--form", "closed", "-o", str(tmp_path)])
    assert exc.value.code == 2 and "--target" in capsys.readouterr().err


def test_missing_directory_exits_2(paper_path, tmp_path, capsys):
    missing = tmp_path / "no" / "such"
    assert main(["emit", str(paper_path), "--form", "closed", "--target", "c", "-o", str(missing)]) == 2
    err = capsys.readouterr().err
    assert str(missing) in err and "does not exist" in err
    assert not (tmp_path / "no").exists()


def test_directory_that_is_a_file_exits_2(paper_path, tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["emit", str(paper_path), "--form", "closed", "--target", "c", "-o", str(f)]) == 2
    assert "is not a directory" in capsys.readouterr().err
    assert f.read_text() == "x"


def test_failure_leaves_no_half_written_file(paper_path, tmp_path, capsys):
    """A name already taken by a directory makes the last rename impossible: nothing is written,
    and no temporary is left behind."""
    (tmp_path / "industrial_6dof.h").mkdir()
    assert main(["emit", str(paper_path), "--form", "closed", "--target", "python", "--target", "c", "-o", str(tmp_path)]) == 2
    assert "industrial_6dof.h" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["industrial_6dof.h"]


def test_failure_while_writing_leaves_nothing(paper_path, tmp_path, capsys, monkeypatch):
    """A write that fails half-way (disk full) leaves neither the files nor their temporaries."""
    real = cio.os.fdopen
    calls = []

    def failing(fd, *args, **kwargs):
        calls.append(fd)
        if len(calls) == 2:
            cio.os.close(fd)
            raise OSError(28, "No space left on device")
        return real(fd, *args, **kwargs)

    monkeypatch.setattr(cio.os, "fdopen", failing)
    assert main(["emit", str(paper_path), "--form", "closed", "--target", "c", "-o", str(tmp_path)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_unwritable_directory_exits_2(paper_path, tmp_path, capsys):
    """An existing directory in which no file can be created: a read-only one, or for root (who
    may write anywhere else) /proc/sys, where the kernel refuses new files."""
    import os

    if os.geteuid() == 0:
        ro = "/proc/sys"
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
    assert main(["emit", str(paper_path), "--form", "closed", "--target", "text", "-o", str(ro)]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_console_script(paper_path, tmp_path):
    r = subprocess.run([sys.executable, "-m", "calcgraph", "emit", str(paper_path), "--form", "closed", "--target", "c",
                        "-o", str(tmp_path / "missing")], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "does not exist" in r.stderr


def mechanism_named(name: str) -> str:
    """test_mechanism's two-joint mechanism file under another name."""
    from test_mechanism import GOOD

    return GOOD.replace('name = "two"', f"name = {name!r}")


@pytest.mark.parametrize("first, second", [("a b", "a-b"), ("a-b", "a_b"), ("a_b", "a b")])
def test_names_that_share_a_name_do_not_overwrite_each_other(tmp_path, capsys, first, second):
    """``a b``, ``a-b`` and ``a_b`` all give the files a_b.*: the second mechanism's emit into the
    same directory is refused (exit 2, naming the file and both mechanisms) and leaves the first's
    files as they were; the same mechanism again replaces its own files."""
    out = tmp_path / "out"
    out.mkdir()
    for name in (first, second):
        (tmp_path / f"{name}.toml").write_text(mechanism_named(name))
    targets = ["--target", "c", "--target", "python", "--target", "text"]
    assert main(["emit", str(tmp_path / f"{first}.toml"), "--form", "closed", *targets, "-o", str(out)]) == 0
    before = {p.name: p.read_text() for p in out.iterdir()}
    assert sorted(before) == ["a_b.c", "a_b.h", "a_b.py", "a_b.txt"]
    capsys.readouterr()
    assert main(["emit", str(tmp_path / f"{second}.toml"), "--form", "closed", *targets, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "a_b." in err and f"mechanism '{first}'" in err and f"'{second}'" in err and "not replaced" in err
    assert {p.name: p.read_text() for p in out.iterdir()} == before
    assert main(["emit", str(tmp_path / f"{first}.toml"), "--form", "closed", *targets, "-o", str(out)]) == 0
    assert {p.name: p.read_text() for p in out.iterdir()} == before


def test_a_file_calcgraph_did_not_write_is_not_replaced(tmp_path, capsys):
    """A file of the user's that has the name an emitted file would take is left alone (exit 2)."""
    (tmp_path / "m.toml").write_text(mechanism_named("arm"))
    (tmp_path / "arm.py").write_text("# my own arm.py\n")
    assert main(["emit", str(tmp_path / "m.toml"), "--form", "closed", "--target", "c", "--target", "python",
                 "-o", str(tmp_path)]) == 2
    assert "arm.py" in capsys.readouterr().err
    assert (tmp_path / "arm.py").read_text() == "# my own arm.py\n"
    assert not (tmp_path / "arm.c").exists()


def test_every_emitted_file_names_its_mechanism_exactly(tmp_path):
    """The first line of each file names the mechanism, with the characters a comment or a
    docstring cannot hold written as %XX, so that distinct names are told apart."""
    from calcgraph.backends._code import read_origin
    from calcgraph.compiler.textio import parse_graph
    from calcgraph.emit import emit_files

    seen = set()
    for name in ("a b", "a-b", "a_b", "a*/b", 'a"b', "a%2Fb", "a/b", "ä\nb"):
        g = parse_graph("q_1 = coordinate(1)\nK = cos(q_1)\nH_1_1 = 2*K\nhG_1 = K\noutputs H_1_1, hG_1\n")
        g.name = name
        origins = {read_origin(text) for text in emit_files(g, ["c", "python", "numpy", "text"]).values()}
        assert len(origins) == 1 and None not in origins, name
        seen |= origins
    assert len(seen) == 8
