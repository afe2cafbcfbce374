"""Files: every writer replaces only a regular file (``-o -`` is stdout), an interrupted write
leaves no temporary behind, and ``convert`` escapes the names it writes."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.backends.text import print_text
from calcgraph.cli import main
from calcgraph.compiler import store
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.convert import convert_text, toml_string


def _specials(tmp_path):
    """A symbolic link to a file, a dangling one, a FIFO and a socket, each with what it is."""
    (tmp_path / "real.txt").write_text("mine\n")
    os.symlink(tmp_path / "real.txt", tmp_path / "link")
    os.symlink(tmp_path / "nowhere", tmp_path / "dangling")
    os.mkfifo(tmp_path / "fifo")
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(tmp_path / "sock"))
    return {"link": "symbolic link", "dangling": "symbolic link", "fifo": "not a regular file",
            "sock": "not a regular file"}, sock


def _unchanged(tmp_path) -> None:
    assert (tmp_path / "real.txt").read_text() == "mine\n"
    assert (tmp_path / "link").is_symlink() and (tmp_path / "dangling").is_symlink()
    assert not (tmp_path / "nowhere").exists()
    assert (tmp_path / "fifo").is_fifo() and (tmp_path / "sock").is_socket()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("command", ["print", "convert", "save"])
def test_writers_replace_only_regular_files(paper_path, root, tmp_path, capsys, command):
    """print -o, convert -o and build --save refuse a symbolic link (even a dangling one), a FIFO
    and a socket with exit 2, leaving each as it was (root's ``print -o /dev/full`` used to turn
    the device into a text file)."""
    kinds, sock = _specials(tmp_path)
    try:
        for name, kind in kinds.items():
            target = str(tmp_path / name)
            argv = {"print": ["print", str(paper_path), "-o", target],
                    "convert": ["convert", str(root / "tests" / "fixtures" / "ur5.urdf"), "-o", target],
                    "save": ["build", str(paper_path), "--save", target]}[command]
            assert main(argv) == 2, name
            err = capsys.readouterr().err
            assert target in err and kind in err and "Traceback" not in err
            _unchanged(tmp_path)
    finally:
        sock.close()


def test_emit_replaces_only_regular_files(paper_path, tmp_path, capsys):
    kinds, sock = _specials(tmp_path)
    try:
        for name in kinds:
            os.rename(tmp_path / name, tmp_path / "industrial_6dof.py")
            assert main(["emit", str(paper_path), "--form", "closed", "--target", "python", "-o", str(tmp_path)]) == 2
            assert "industrial_6dof.py" in capsys.readouterr().err
            os.rename(tmp_path / "industrial_6dof.py", tmp_path / name)
            _unchanged(tmp_path)
    finally:
        sock.close()


def test_a_dash_is_stdout(paper_path, root, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["print", str(paper_path), "-o", "-"]) == 0
    assert capsys.readouterr().out == print_text(build(paper_path).graph)
    assert main(["convert", str(root / "tests" / "fixtures" / "ur5.urdf"), "-o", "-"]) == 0
    assert capsys.readouterr().out.count("[[joint]]") == 6
    assert list(tmp_path.iterdir()) == []


from test_store import CHILD  # noqa: E402 - pauses inside the database's write, or before a rename


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("what", ["save", "print"])
def test_an_interrupted_write_leaves_no_temporary(paper_path, tmp_path, sig, status, what):
    """Ctrl-C or SIGTERM in the middle of build --save (inside the database's transaction) or of
    print -o (before the rename): the command ends with 130 or 143, the previous file is intact,
    and neither the temporary file nor a journal is left behind."""
    target = tmp_path / ("model.db" if what == "save" else "model.txt")
    first = {"save": ["build", str(paper_path), "--pipeline", "zero-one", "--save", str(target)],
             "print": ["print", str(paper_path), "--pipeline", "zero-one", "-o", str(target)]}[what]
    assert main(first) == 0
    before = target.read_bytes()
    argv = first[:3] + ["zero-one,cse"] + first[4:]
    proc = subprocess.Popen([sys.executable, "-c", CHILD, "transaction" if what == "save" else "rename", *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        time.sleep(0.2)
        os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == status and "Traceback" not in err, err
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]
    if what == "save":
        assert print_text(store.load(target)) == print_text(build(paper_path, "zero-one").graph)


# ------------------------------------------------------------------------------------ convert
URDF = """<?xml version="1.0"?>
<robot name="{robot}">
  <link name="base"/>
  <link name="{link}">
    <inertial><origin xyz="0.1 0 0.05"/><mass value="1.5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial>
  </link>
  <link name="l3">
    <inertial><origin xyz="0 0.2 0"/><mass value="2"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.03"/></inertial>
  </link>
  <joint name="{joint}" type="revolute"><parent link="base"/><child link="{link}"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="revolute"><parent link="{link}"/><child link="l3"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/></joint>
</robot>
"""


@pytest.mark.parametrize("link, joint, robot", [
    ("l2&#10;rpy = [1.5, 0, 0]&#10;#", "j1", "arm"),  # a newline that would start a line of TOML
    ("l2&#13;x = 1", "j&#9;1", "arm &quot;2&quot;"),  # a carriage return, a tab, quotes
    ("l2\x7f", "j1\\", "arm&#x1F600;"),                # DEL (not allowed in TOML), a backslash, an emoji
])
def test_convert_escapes_the_names_it_writes(tmp_path, link, joint, robot):
    """A URDF whose link, joint and robot names hold newlines, control characters, quotes or
    backslashes converts to valid TOML that describes the same robot: the same names, and the same
    H, C and h^G (the newline once made the link's comment a real ``rpy`` line, another robot)."""
    urdf = tmp_path / "odd.urdf"
    urdf.write_text(URDF.format(link=link, joint=joint, robot=robot), encoding="utf-8")
    text = convert_text(urdf)
    data = tomllib.loads(text)
    out = tmp_path / "odd.toml"
    out.write_text(text, encoding="utf-8")
    a, b = build(urdf, "zero-one"), build(out, "zero-one")
    assert a.mechanism == b.mechanism
    assert [j["name"] for j in data["joint"]] == [jt.name for jt in a.mechanism.joints]
    assert all(not line.lstrip().startswith("rpy") for line in text.splitlines())
    Q = np.random.default_rng(2).uniform(-3, 3, (5, 2))
    x, y = model_arrays(a.graph, Q), model_arrays(b.graph, Q)
    for key in ("H", "C", "hG"):
        np.testing.assert_array_equal(x[key], y[key])


def test_toml_string_round_trips_any_text():
    for text in ["plain", "a\nb", "\x00\x1f\x7f", 'q"\\', "tab\t", "😀 é", "a\r\nb", "\u2028"]:
        s = toml_string(text)
        assert "\n" not in s and "\r" not in s
        assert tomllib.loads(f"k = {s} # {s}\n")["k"] == text
