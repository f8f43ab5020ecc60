"""The documentation runs: every example command of docs/cli.md (with the output it shows),
every code block of docs/tutorial.md, the example list of docs/format.md, the packaging
metadata (LICENSE, SPDX license) and ``python -m tsplines``."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import tsplines

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def code_blocks(text):
    """(language, body) of every fenced block, in order."""
    return [(m.group(1), m.group(2)) for m in
            re.finditer(r"^```(\w*)\n(.*?)^```", text, flags=re.S | re.M)]


def _number(token):
    try:
        return float(token.strip(",;:()[]"))
    except ValueError:
        return None


def _normal(line):
    line = re.sub(r"\d+\.\d+ s\)", "<t> s)", line.rstrip())  # "(sweep, 0.05 s)"
    if "│" in line:  # a row of the rounds table: its last cell is a time
        cells = line.split("│")
        line = "│".join(cells[:-2] + ["<t>", cells[-1]])
    return line


def line_matches(doc, got):
    """A documented output line against the actual one: same words, numbers equal to
    1e-6 relative (round-off sized ones, below 1e-12, are any round-off), a trailing
    ``...`` standing for the rest of the line, timings ignored."""
    doc, got = _normal(doc), _normal(got)
    prefix = doc.endswith("...")
    a = doc[:-3].split() if prefix else doc.split()
    b = got.split()
    if (len(b) < len(a)) if prefix else (len(a) != len(b)):
        return False
    for x, y in zip(a, b):
        if x == y:
            continue
        u, v = _number(x), _number(y)
        if u is None or v is None:
            return False
        if abs(u) < 1e-12 and abs(v) < 1e-12:
            continue
        if abs(u - v) > 1e-6 * max(abs(u), abs(v)):
            return False
    return True


def cli_examples():
    """(command, expected output lines or None, expected exit code) from docs/cli.md."""
    out = []
    for lang, body in code_blocks((DOCS / "cli.md").read_text()):
        lines = body.splitlines()
        if any(line.startswith("$ ") for line in lines):
            k = 0
            while k < len(lines):
                cmd = lines[k][2:]
                k += 1
                shown = []
                while k < len(lines) and not lines[k].startswith("$ "):
                    shown.append(lines[k])
                    k += 1
                code = 0
                if cmd.endswith("; echo $?"):
                    cmd = cmd[: -len("; echo $?")]
                    code = int(shown.pop())
                out.append((cmd, shown, code))
        elif lang == "sh":
            for line in lines:
                cmd = line.split("#")[0].strip()
                # synopses ([optional], a|b, (choices)) are not commands
                if cmd.startswith("tsplines ") and not re.search(r"[\[\]|()]", cmd):
                    out.append((cmd, None, 0))
    return out


@pytest.fixture
def sample_folder(tmp_path, monkeypatch):
    pytest.importorskip("click")
    pytest.importorskip("matplotlib")
    pytest.importorskip("rhino3dm")
    monkeypatch.chdir(tmp_path)
    tsplines.io.write_examples(".")
    return tmp_path


def test_write_examples_writes_what_the_docs_use(sample_folder):
    names = {p.name for p in sample_folder.iterdir()}
    for name in tsplines.io.example_names():
        assert f"{name}.json" in names
    assert {"grid6.json", "refined.json", "line5.json", "patch.3dm"} <= names
    assert len(tsplines.read("grid6.json")) == 36
    assert len(tsplines.read("refined.json")) == 39
    assert len(tsplines.read("line5.json")) == 30
    with pytest.raises(tsplines.WriteError, match="not an existing directory"):
        tsplines.io.write_examples(sample_folder / "missing")


def test_cli_md_commands_run_and_print_what_is_shown(sample_folder, capsys):
    from tsplines.cli import main
    examples = cli_examples()
    assert len(examples) >= 10
    for cmd, shown, code in examples:
        args = shlex.split(cmd)
        assert args[0] == "tsplines"
        if any(a.endswith((".step", ".stp")) for a in args):
            pytest.importorskip("OCP")
        got = main(args[1:])
        out, err = capsys.readouterr()
        assert got == code, (cmd, got, err)
        if shown is None:
            continue
        lines = [line for line in out.splitlines() if line.strip()]
        k = 0
        for doc in (d for d in shown if d.strip()):
            while k < len(lines) and not line_matches(doc, lines[k]):
                k += 1
            assert k < len(lines), f"{cmd}: the documented line {doc!r} is not in\n{out}"
            k += 1


def test_line_matcher_is_not_lenient():
    assert line_matches("control points:  39 -> 38", "control points:  39 -> 38")
    assert not line_matches("control points:  39 -> 38", "control points:  39 -> 37")
    assert line_matches("residue norm:    8.777e-17", "residue norm:    1.2e-16")
    assert not line_matches("residue norm:    4.490e-01", "residue norm:    4.491e-01")
    assert line_matches("1.0 1.0 1.0000000115740741 0.99 ...", "1.0 1.0 1.000000011574074 0.99 5")
    assert not line_matches("wrote a.json", "wrote b.json")


def test_tutorial_runs(tmp_path, monkeypatch, capsys):
    pytest.importorskip("click")
    pytest.importorskip("matplotlib")
    pytest.importorskip("meshio")
    pytest.importorskip("rhino3dm")  # the extras its section 1 installs
    from tsplines.cli import main
    monkeypatch.chdir(tmp_path)
    text = (DOCS / "tutorial.md").read_text()
    # only the extras of section 1's install line are importable
    extras = re.search(r"pip install -e '\.\[([\w,]+)\]'", text).group(1).split(",")
    modules = {"cli": ["click", "rich"], "plot": ["matplotlib"], "mesh": ["meshio"],
               "rhino": ["rhino3dm"], "step": ["OCP"]}
    assert set(extras) <= set(modules)
    for extra, names in modules.items():
        if extra not in extras:
            for name in names:
                monkeypatch.setitem(sys.modules, name, None)
    namespace = {}
    ran_python = ran_cli = 0
    # python blocks and the indented command lines, in document order
    pieces = re.finditer(r"^```python\n(.*?)^```|^    (tsplines [^\n]*)$", text, flags=re.S | re.M)
    for m in pieces:
        if m.group(1) is not None:
            exec(compile(m.group(1), "docs/tutorial.md", "exec"), namespace)
            ran_python += 1
        else:
            assert main(shlex.split(m.group(2))[1:]) == 0, capsys.readouterr().err
            ran_cli += 1
    assert ran_python >= 6 and ran_cli >= 1
    for name in ("preimage.png", "surface.png", "refined.json", "simple.json", "simple.vtu",
                 "simple.iga", "simple.3dm", "before_after.png"):
        assert (tmp_path / name).is_file(), name


def test_format_md_lists_every_bundled_example():
    text = (DOCS / "format.md").read_text()
    m = re.search(r"bundled examples \(`tsplines.io.example_names\(\)`: (.*?)\)", text, re.S)
    listed = re.findall(r"`(\w+)`", m.group(1))
    assert sorted(listed) == tsplines.io.example_names()


def test_tutorial_lists_every_bundled_example():
    text = (DOCS / "tutorial.md").read_text()
    m = re.search(r"\(`tsplines.io.example_names\(\)`\): (.*?)\.\n", text, re.S)
    assert sorted(re.findall(r"`(\w+)`", m.group(1))) == tsplines.io.example_names()


def test_license():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License")
    assert "Copyright (c) 2026 the tsplines developers" in text
    import tomllib
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["project"]["license"] == "MIT"
    assert meta["project"]["license-files"] == ["LICENSE"]
    requires = meta["build-system"]["requires"]
    assert any(re.fullmatch(r"setuptools>=(\d+)", r) and int(r.split(">=")[1]) >= 77
               for r in requires)


def test_python_m_tsplines(tmp_path):
    pytest.importorskip("click")
    env = {"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"}
    run = subprocess.run([sys.executable, "-m", "tsplines", "info",
                          str(tsplines.io.example_path("tensor_grid"))],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "control points:   56" in run.stdout
    bad = subprocess.run([sys.executable, "-m", "tsplines", "info", "missing.json"],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert bad.returncode == 2 and "no such file" in bad.stderr
