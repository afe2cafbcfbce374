"""Issue 26's reproducers, each a test: hostile input ends with one line on stderr naming the file,
key or option and exit status 2 (1 for output that cannot be written), without a traceback, a
hang or memory past the budget. The cases that could hang or take the machine if they regressed
(devices, FIFOs) run in a child process under a timeout and an address-space limit."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from calcgraph.cli import main
from calcgraph.compiler.errors import InputError

Q = "--q=0.1,0.2,0.3,0.4,0.5,0.6"
BIG = "1" + "0" * 400  # 400 digits


def _one_line(capsys, *words: str) -> str:
    """stderr of the command just run: one line, no traceback, containing ``words``."""
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith("calcgraph: error: ") and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    return err


def _child(script: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    """``script`` in a fresh interpreter under a 3 GB address-space limit and a timeout."""
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))

    return subprocess.run([sys.executable, "-c", textwrap.dedent(script)], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, preexec_fn=limit)


CASES = r"""
import contextlib, io, json, sys
from calcgraph.cli import main
out = []
for argv in json.loads(sys.argv[1]) if len(sys.argv) > 1 else ARGVS:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    out.append([rc, err.getvalue()])
print(json.dumps(out))
"""


def _cases(argvs: list[list[str]], cwd: Path) -> list[tuple[int, str]]:
    """Each command line run by ``main`` in one child process: (exit status, stderr)."""
    r = _child(CASES.replace("ARGVS", json.dumps(argvs)), cwd)
    assert r.returncode == 0, r.stderr[-2000:]
    return [tuple(x) for x in json.loads(r.stdout)]


def test_1_2_12_devices_and_fifos_are_refused_before_they_are_read(tmp_path, paper_path):
    """#1 ``--params /dev/zero`` (8 GB, then a MemoryError), #2 ``build /dev/zero`` (read without
    end), #12 a FIFO as a mechanism or parameter file (blocked for ever); the same for every other
    input: pipeline, study, URDF and database files."""
    os.mkfifo(tmp_path / "f")
    os.mkfifo(tmp_path / "f.db")
    os.mkfifo(tmp_path / "f.toml")
    os.mkfifo(tmp_path / "f.urdf")
    p = str(paper_path)
    argvs = [["eval", p, "--symbolic", Q, "--params", "/dev/zero"],
             ["eval", p, "--symbolic", Q, "--params", "/dev/urandom"],
             ["build", "/dev/zero"], ["build", "f"], ["build", "f.urdf"], ["build", "f.db"],
             ["eval", p, "--symbolic", Q, "--params", "f"], ["build", p, "--pipeline", "./f.toml"],
             ["study", "run", "f.toml", "-o", "out"], ["query", "f.db", "levels"]]
    kinds = ["a character device", "a character device", "a character device"] + ["a FIFO"] * 7
    for argv, kind, (rc, err) in zip(argvs, kinds, _cases(argvs, tmp_path)):
        assert rc == 2 and err.count("\n") == 1 and kind in err and "regular file" in err, (argv, err)
        named = argv[-1] if argv[-1] not in ("levels", "out") else argv[1] if argv[0] != "study" else "f.toml"
        assert named.lstrip("./") in err, (argv, err)
    assert not (tmp_path / "out").exists()


def test_the_input_limit(tmp_path, paper_path, capsys):
    """``--max-input``: a file past it is refused naming the file and the option; the default
    (64 MB) takes the examples."""
    assert main(["build", str(paper_path), "--max-input", "1KB"]) == 2
    _one_line(capsys, str(paper_path), "more than the input limit of 1 kB", "--max-input")
    assert main(["build", str(paper_path), "--max-input", "64kB"]) == 0
    for bad in ("0", "lots", BIG + "GB"):
        assert main(["build", str(paper_path), "--max-input", bad]) == 2
        _one_line(capsys, "--max-input")


def test_3_a_400_digit_parameter_value(tmp_path, paper_path, capsys):
    (tmp_path / "p.toml").write_text(f"m_2 = {BIG}\n")
    assert main(["eval", str(paper_path), "--symbolic", Q, "--params", str(tmp_path / "p.toml")]) == 2
    _one_line(capsys, "p.toml", "key 'm_2'", "too large")


def test_4_sizes_of_400_digits(tmp_path, paper_path, capsys):
    """A budget, a row's memory cap or a pipeline file's ``[budget] memory`` of 10^400 GB."""
    (tmp_path / "b.toml").write_text(f'pipeline = "zero-one"\n[budget]\nmemory = "{BIG}GB"\n')
    (tmp_path / "s.toml").write_text('pipeline = "zero-one"\n[budget]\nseconds = 1e400\n')
    p = str(paper_path)
    for argv, words in ((["build", p, "--budget-memory", BIG + "GB"], ["--budget-memory", "more than any machine"]),
                        (["compare", p, "--pipelines", "zero-one", "--memory", BIG + "GB"], ["--memory", "more than"]),
                        (["build", p, "--pipeline", str(tmp_path / "b.toml")], ["b.toml", "key 'memory'"]),
                        (["build", p, "--pipeline", str(tmp_path / "s.toml")], ["s.toml", "key 'seconds'"]),
                        (["build", p, "--budget-seconds", "1e400"], ["--budget-seconds"]),
                        (["build", p, "--budget-terms", BIG], ["--budget-terms"]),
                        (["build", p, "--budget-terms", "1_0"], ["--budget-terms"]),
                        (["build", p, "--pipeline", f"expand{{max-terms={BIG}}}"], ["max-terms", "at most"]),
                        (["build", p, "--pipeline", f"expand{{max-growth={BIG}}}"], ["max-growth", "at most"]),
                        (["build", p, "--pipeline", f"repeat{{times={BIG}}}(cse)"], ["times=N"]),
                        (["compare", p, "--pipelines", "best", "--permute", "--max", BIG], ["--max"]),
                        (["compare", p, "--pipelines", "best", "--jobs", BIG], ["--jobs"])):
        assert main(argv) == 2, argv
        _one_line(capsys, *words)
    study = tmp_path / "study.toml"
    study.write_text(f'name = "x"\n[limits]\nmemory = "{BIG}GB"\n[[mechanism]]\npath = "{p}"\n'
                     '[[pipeline]]\nspec = "zero-one"\n')
    assert main(["study", "run", str(study), "-o", str(tmp_path / "out")]) == 2
    _one_line(capsys, "study.toml", "limits.memory")


def test_5_groups_nested_3000_deep(tmp_path, paper_path, capsys):
    spec = "repeat{times=1}(" * 3000 + "cse" + ")" * 3000
    assert main(["build", str(paper_path), "--pipeline", spec]) == 2
    err = _one_line(capsys, "--pipeline", "nested more than 32 deep")
    assert len(err) < 400  # the message quotes the spec near the place, not all 51,000 characters
    nested = "[[pass]]\nrepeat = 1\n" + "".join("[[pass" + ".pass" * k + "]]\nrepeat = 1\n" for k in range(1, 40))
    (tmp_path / "deep.toml").write_text(nested + "[[pass" + ".pass" * 40 + "]]\nname = \"cse\"\n")
    assert main(["build", str(paper_path), "--pipeline", str(tmp_path / "deep.toml")]) == 2
    _one_line(capsys, "deep.toml", "nested more than 32 deep")
    assert main(["build", str(paper_path), "--pipeline", "repeat{times=1}(" * 32 + "zero-one" + ")" * 32]) == 0


@pytest.mark.parametrize("value", ["-5", "nan", "inf", "0", BIG])
def test_6_7_a_connect_timeout_that_is_no_time(tmp_path, paper_path, capsys, value):
    study = tmp_path / "s.toml"
    study.write_text(f'name = "s"\n[[mechanism]]\npath = "{paper_path}"\n[[pipeline]]\nspec = "zero-one"\n')
    out = tmp_path / "D"
    argv = ["study", "run", str(study), "-o", str(out), "--executor", "dask://127.0.0.1:1",
            "--connect-timeout", value]
    assert main(argv) == 2
    _one_line(capsys, "--connect-timeout", "positive number of seconds")
    assert not out.exists()


def test_8_output_that_cannot_be_written(tmp_path, paper_path):
    """stdout on a full disk, or a pipe whose reader went away: one line, exit 1."""
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "calcgraph", "print", str(paper_path)], stdout=full,
                           stderr=subprocess.PIPE, text=True, timeout=120)
    assert r.returncode == 1 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "stdout: cannot write: No space left on device" in r.stderr
    proc = subprocess.Popen([sys.executable, "-m", "calcgraph", "print", str(paper_path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the reader goes away before the first line (the printout is 400 kB)
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 1
    assert err.count("\n") == 1 and "stdout: the reader closed the pipe" in err and "Traceback" not in err
    with open("/dev/full", "w") as full:  # what argparse prints (--help) is flushed and checked too
        r = subprocess.run([sys.executable, "-m", "calcgraph", "--help"], stdout=full, stderr=subprocess.PIPE,
                           text=True, timeout=120)
    assert r.returncode == 1 and "No space left on device" in r.stderr and "Traceback" not in r.stderr


def test_a_file_name_too_long(tmp_path, paper_path, capsys):
    """A name longer than the file system takes, as input or output: exit 2 naming it."""
    long = str(tmp_path / ("x" * 300))
    for argv in (["build", long], ["build", str(paper_path), "--save", long + ".db"],
                 ["print", str(paper_path), "-o", long], ["emit", str(paper_path), "--form", "closed", "--target", "c", "-o", long]):
        assert main(argv) == 2, argv
        _one_line(capsys, "x" * 100)


def _study(tmp_path: Path, table: str) -> Path:
    study = tmp_path / "g.toml"
    study.write_text(f'name = "g"\n[[mechanism]]\n{table}\n[[pipeline]]\nspec = "zero-one"\n')
    return study


def test_11_a_glob_from_the_root_is_refused(tmp_path, capsys):
    """``glob = "/**/*.urdf"`` walked the whole file system; it is refused at once, and so is a
    relative pattern that climbs to the root. With ``from_root = true`` the walk is bounded."""
    depth = len(tmp_path.resolve().parts)
    for pattern in ("/**/*.urdf", "../" * depth + "**/*.urdf"):
        assert main(["study", "run", str(_study(tmp_path, f'glob = "{pattern}"')), "-o", str(tmp_path / "o")]) == 2
        _one_line(capsys, "g.toml", "key 'glob'", "from its root", "from_root = true")
    assert not (tmp_path / "o").exists()


def test_11_a_glob_is_bounded(tmp_path, capsys, monkeypatch, root):
    from calcgraph.study import spec

    for i in range(30):
        (tmp_path / "robots" / f"d{i}").mkdir(parents=True)
        (tmp_path / "robots" / f"d{i}" / f"r{i}.urdf").write_bytes((root / "examples" / "robots" / "ur5.urdf").read_bytes())
    monkeypatch.setattr(spec, "MAX_GLOB_MATCHES", 10)
    assert main(["study", "run", str(_study(tmp_path, 'glob = "robots/**/*.urdf"')), "-o", str(tmp_path / "o")]) == 2
    _one_line(capsys, "key 'glob'", "matches more than 10 paths")
    monkeypatch.setattr(spec, "MAX_GLOB_MATCHES", 1000)
    monkeypatch.setattr(spec, "MAX_GLOB_ENTRIES", 40)
    assert main(["study", "run", str(_study(tmp_path, 'glob = "robots/**/*.toml"')), "-o", str(tmp_path / "o")]) == 2
    _one_line(capsys, "key 'glob'", "more than 40 directory entries")
    monkeypatch.setattr(spec, "MAX_GLOB_ENTRIES", 100_000)
    found = spec.bounded_glob(tmp_path, "robots/**/*.urdf", lambda m, k: InputError(m, key=k))
    import glob

    assert [str(p) for p in found] == sorted(glob.glob(str(tmp_path / "robots/**/*.urdf"), recursive=True))
    (tmp_path / "robots" / "d0" / "loop").symlink_to(tmp_path / "robots")  # ** follows no link to a directory
    assert len(spec.bounded_glob(tmp_path, "robots/**/*.urdf", lambda m, k: InputError(m, key=k))) == 30


def test_also_found_an_empty_file_given_as_a_model(tmp_path, capsys):
    (tmp_path / "empty.db").write_bytes(b"")
    assert main(["build", str(tmp_path / "empty.db")]) == 2
    err = _one_line(capsys, "empty.db", "an empty file, not a model database")
    assert "schema version" not in err
    import sqlite3

    sqlite3.connect(tmp_path / "other.db").execute("CREATE TABLE t (x)").connection.close()
    assert main(["eval", str(tmp_path / "other.db"), Q]) == 2
    _one_line(capsys, "other.db", "without the tables of a model")


def test_also_found_numbers_in_a_urdf_too_large_or_written_like_1_0(tmp_path, capsys, root):
    text = (root / "examples" / "robots" / "ur5.urdf").read_text()
    for value, words in (("1e400", "is too large"), (BIG, "is too large"), ("1_0", "malformed number '1_0'"),
                         ("١", "malformed number")):
        bad = tmp_path / "bad.urdf"
        bad.write_text(text.replace('<mass value="3.7"/>', f'<mass value="{value}"/>', 1))
        assert bad.read_text() != text
        assert main(["build", str(bad)]) == 2
        err = _one_line(capsys, "bad.urdf", "key 'value'", words)
        assert "malformed" not in err or "malformed" in words


def test_also_found_1_0_is_not_ten_on_the_command_line(paper_path, capsys):
    assert main(["eval", str(paper_path), "--q=1_0,0,0,0,0,0"]) == 2
    _one_line(capsys, "--q", "'1_0' is not a number")
    assert main(["eval", str(paper_path), "--symbolic", Q, "--param", "m_2=1_0"]) == 2
    _one_line(capsys, "--param", "'1_0' is not a number")


def test_also_found_a_nan_parameter_is_named_once(tmp_path, paper_path, capsys):
    (tmp_path / "p.toml").write_text("m_2 = nan\n")
    assert main(["eval", str(paper_path), "--symbolic", Q, "--params", str(tmp_path / "p.toml")]) == 2
    err = _one_line(capsys, "p.toml", "not a finite number")
    assert err.count("m_2") == 1
    assert main(["eval", str(paper_path), "--symbolic", Q, "--param", "m_2=nan"]) == 2
    assert _one_line(capsys, "--param", "not a finite number").count("m_2") == 1


CHAIN = r"""
import sys
from calcgraph.api import build
from calcgraph.compiler.budget import Budget, BudgetExceeded, resident_bytes
from calcgraph.compiler.mechanism import mechanism_from_dict
axes = [[0, 0, 1], [1, 0, 0], [0, 1, 0]]
joints = [{"name": f"j{i}", "type": "revolute", "parent": "base" if i == 0 else f"j{i - 1}",
           "axis": axes[i % 3], "from_parent": [0, 0.1, 0.2], "to_joint": [0.05, 0, 0.1], "mass": 1.5,
           "inertia": [0.1, 0.12, 0.13]} for i in range(1500)]
mech = mechanism_from_dict({"name": "chain", "joint": joints}, "chain")
limit = resident_bytes() + (150 << 20)
try:
    build(mech, "zero-one", budget=Budget(memory=limit))
    print("fitted")
except BudgetExceeded as exc:
    hwm = [int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmHWM")][0]
    print(exc.where, (hwm - limit) / (150 << 20))
"""


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads the peak from /proc")
def test_also_found_forming_holds_its_memory_budget(tmp_path):
    """The 1,500-joint closed form peaked at 3.94 GB against its 3 GB budget: the watchdog let
    forming, which polls nothing, run to 1.25 times the ceiling. It now stops forming at the
    ceiling; what passes it is what a twentieth of a second allocates (a few MB; on a loaded
    machine the signal waits for the C call running), a small part of the 150 MB headroom."""
    r = _child(CHAIN, tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    *where, ratio = r.stdout.split()
    assert " ".join(where) == "forming the model" and 0.0 <= float(ratio) < 0.25, r.stdout
