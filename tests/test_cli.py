"""The command line tool (tsplines.cli), run in-process through ``main(argv)``.

Every command on the bundled examples (copied into tmp_path first) or on small surfaces
built here; outputs are read back and compared with the library; bad input gives a
one-line error, the documented exit code, no traceback, no partial file and an
untouched input file.
"""

import builtins
import errno
import json
import os
import shutil
import subprocess
import sys
import warnings
from fractions import Fraction as F

import numpy as np
import pytest

import tsplines
from tsplines import testing as tt
from tsplines.cli import COMMANDS, main

click = pytest.importorskip("click")



# ---------------------------------------------------------------------- helpers
def run(capsys, *args):
    """Run the tool; returns (exit code, stdout, stderr)."""
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def assert_error(err, code, expected_code):
    """One line on stderr, no traceback, the expected exit code."""
    assert code == expected_code, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("tsplines") and "error:" in lines[0], err
    assert "Traceback" not in err


def example(tmp_path, name):
    dst = tmp_path / f"{name}.json"
    shutil.copy(tsplines.io.example_path(name), dst)
    return dst


def bspline(n=5, seed=0, dim=3):
    """A clamped cubic B-spline surface with n x n control points on [0, n-3]^2."""
    knots = [0] * 4 + list(range(1, n - 3)) + [n - 3] * 4
    cp = np.random.default_rng(seed).random((n, n, dim))
    return tsplines.TSpline.from_bspline(knots, knots, cp)


@pytest.fixture
def grid6(tmp_path):
    """6 x 6 B-spline on [0, 3]^2 (36 points)."""
    path = tmp_path / "grid6.json"
    tsplines.write(bspline(6), path, name="grid6")
    return path


@pytest.fixture
def line5(tmp_path):
    """5 x 5 B-spline with the knot line s = 1/2 inserted: simplify removes 5 points."""
    path = tmp_path / "line5.json"
    tsplines.write(tsplines.insert_knot_line(bspline(5), s=F(1, 2)).surface, path)
    return path


@pytest.fixture
def refined(tmp_path):
    """grid6 with the point (3/2, 1) inserted (39 points); (5, 4) is removable."""
    path = tmp_path / "refined.json"
    tsplines.write(tsplines.insert(bspline(6), F(3, 2), 1).surface, path)
    return path


def snapshot(folder):
    """Every file (relative path -> bytes) and directory under ``folder``."""
    out = {}
    for root, dirs, files in os.walk(folder):
        rel = os.path.relpath(root, folder)
        out[rel] = "<dir>"
        for name in files:
            with open(os.path.join(root, name), "rb") as fh:
                out[os.path.join(rel, name)] = fh.read()
    return out


def same_surface(a, b, tol=1e-12):
    tt.assert_surfaces_equal(a, b, tol=tol)


def default_mode():
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def png_ok(path, size):
    from PIL import Image
    with Image.open(path) as im:
        assert im.format == "PNG"
        assert im.size == size
        pixels = np.asarray(im.convert("L"), dtype=float)
    assert pixels.std() > 5, "blank picture"
    assert (pixels < 128).mean() > 0.002, "almost no dark pixels"


# ---------------------------------------------------------------------- help, version
def test_help_lists_every_command(capsys):
    code, out, err = run(capsys, "--help")
    assert code == 0 and not err
    for name in COMMANDS:
        assert name in out
    assert "Exit codes" in out


@pytest.mark.parametrize("name", COMMANDS)
def test_every_command_has_help_with_an_example(capsys, name):
    code, out, err = run(capsys, name, "--help")
    assert code == 0 and not err
    assert "Example" in out and f"tsplines {name}" in out
    assert "--json" in out


def test_no_arguments_prints_the_overview(capsys):
    code, out, _ = run(capsys)
    assert code == 0 and "Commands:" in out


def test_version(capsys):
    code, out, _ = run(capsys, "--version")
    assert code == 0 and tsplines.__version__ in out


def test_unknown_command_and_option(capsys):
    code, _, err = run(capsys, "frobnicate")
    assert_error(err, code, 2)
    code, _, err = run(capsys, "info", "--frobnicate")
    assert_error(err, code, 2)


def test_import_tsplines_does_not_import_click_or_rich():
    code = ("import sys, tsplines, tsplines.io, tsplines.export; "
            "print(sorted(m for m in ('click', 'rich') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_missing_click_gives_an_install_hint(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "click", None)
    assert main(["info", "x.json"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'tsplines[cli]'" in err


def test_entry_point_exits_with_the_code(capsys, monkeypatch, tmp_path):
    from tsplines.cli import entry_point
    monkeypatch.setattr(sys, "argv", ["tsplines", "info", str(tmp_path / "missing.json")])
    with pytest.raises(SystemExit) as info:
        entry_point()
    assert info.value.code == 2
    assert_error(capsys.readouterr().err, 2, 2)


# ---------------------------------------------------------------------- info
@pytest.mark.parametrize("name", tsplines.io.example_names())
def test_info_on_the_examples(capsys, tmp_path, name):
    path = example(tmp_path, name)
    surface = tsplines.read(path)
    mesh = surface.tmesh
    code, out, err = run(capsys, "info", path)
    assert code == 0 and not err
    assert f"control points:   {len(surface)}" in out
    assert ("analysis-suitable: yes" in out) == mesh.is_analysis_suitable()
    assert f"T-junctions:      {len(mesh.t_junctions())}" in out
    assert "valid:            yes" in out
    code, out, err = run(capsys, "info", path, "--json")
    assert code == 0 and not err
    r = json.loads(out)
    assert r["control_points"] == len(surface) and r["dim"] == surface.dim
    assert r["rational"] == surface.is_rational
    assert r["analysis_suitable"] == mesh.is_analysis_suitable()
    assert r["crossing_extensions"]["count"] == len(mesh.crossing_extensions())
    assert r["t_junctions"]["count"] == len(mesh.t_junctions())
    (s0, s1), (t0, t1) = surface.domain
    assert r["domain"] == {"s": [str(s0), str(s1)], "t": [str(t0), str(t1)]}
    assert r["valid"] is True and r["defects"] == []
    assert r["name"] == name


def test_info_non_as_reports_the_crossings(capsys, tmp_path):
    path = example(tmp_path, "non_as")
    code, out, _ = run(capsys, "info", path, "-v")
    assert code == 0
    assert "analysis-suitable: no (2 crossing pairs" in out
    assert out.count("crosses extension of") == 2


def invalid_mesh_file(tmp_path, grid6):
    doc = json.loads(grid6.read_text())
    doc["edges"]["vertical"] = [e if e[0] != 1 else [1, 0, 4] for e in doc["edges"]["vertical"]]
    doc["knots"]["s"][5] = "5"
    path = tmp_path / "invalid.json"
    path.write_text(json.dumps(doc))
    return path


def test_info_lists_the_defects_of_an_invalid_mesh(capsys, tmp_path, grid6):
    path = invalid_mesh_file(tmp_path, grid6)
    code, out, err = run(capsys, "info", path)
    assert_error(err, code, 2)
    assert "valid:            NO (2 defects)" in out
    assert "[knots] S decreases" in out and "[frame] frame column 1" in out
    code, out, err = run(capsys, "info", path, "--json")
    assert_error(err, code, 2)
    r = json.loads(out)
    assert r["valid"] is False and [d["kind"] for d in r["defects"]] == ["knots", "frame"]


# ---------------------------------------------------------------------- evaluate
def test_evaluate_params_text_is_exact(capsys, tmp_path):
    path = example(tmp_path, "t_junctions")
    surface = tsplines.read(path)
    code, out, err = run(capsys, "evaluate", path, "--params", "0.5,1/3", "-p", "4,0",
                         "-p", "1.25,3.75", "--derivatives", "--normals")
    assert code == 0 and not err
    lines = out.strip().splitlines()
    assert lines[0].startswith("# s t x y z dx/ds")
    rows = np.array([[float(x) for x in ln.split()] for ln in lines[1:]])
    params = np.array([[0.5, 1 / 3], [4, 0], [1.25, 3.75]])
    assert np.array_equal(rows[:, :2], params)
    ds, dt = surface.derivatives(params)
    expected = np.hstack([surface.evaluate(params), ds, dt, surface.normals(params)])
    np.testing.assert_allclose(rows[:, 2:], expected, rtol=0, atol=1e-12)


def test_evaluate_grid_json(capsys, tmp_path):
    path = example(tmp_path, "rational")
    surface = tsplines.read(path)
    code, out, err = run(capsys, "evaluate", path, "--grid", "7", "--json", "-d", "-n")
    assert code == 0 and not err
    r = json.loads(out)
    p = np.array(r["params"])
    assert p.shape == (49, 2)
    (s0, s1), (t0, t1) = surface.domain
    assert p[0].tolist() == [float(s0), float(t0)] and p[-1].tolist() == [float(s1), float(t1)]
    assert p[1, 0] > p[0, 0] and p[1, 1] == p[0, 1]  # s runs fastest
    np.testing.assert_allclose(r["points"], surface.evaluate(p), rtol=0, atol=1e-12)
    ds, dt = surface.derivatives(p)
    np.testing.assert_allclose(r["derivatives"]["s"], ds, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["derivatives"]["t"], dt, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["normals"], surface.normals(p), rtol=0, atol=1e-12)


@pytest.mark.parametrize("args, fragment", [
    (["--params", "5,5"], "outside the domain"),
    (["--params", "0.5"], "two numbers"),
    (["--params", "a,b"], "cannot read the number"),
    ([], "either --params"),
    (["--grid", "3", "-p", "1,1"], "either --params"),
    (["--grid", "1"], "--grid"),
])
def test_evaluate_bad_parameters(capsys, tmp_path, args, fragment):
    path = example(tmp_path, "tensor_grid")
    code, out, err = run(capsys, "evaluate", path, *args)
    assert_error(err, code, 2)
    assert fragment in err and not out


def test_evaluate_normals_need_3d(capsys, tmp_path):
    path = tmp_path / "flat.json"
    tsplines.write(bspline(5, dim=2), path)
    code, _, err = run(capsys, "evaluate", path, "-p", "1,1", "--normals")
    assert_error(err, code, 2)
    assert "3D" in err
    code, out, _ = run(capsys, "evaluate", path, "-p", "1,1")
    assert code == 0 and out.splitlines()[0] == "# s t x y"


# ---------------------------------------------------------------------- insert
def test_insert_writes_the_same_surface(capsys, tmp_path, grid6):
    before = grid6.read_bytes()
    out_path = tmp_path / "out.json"
    code, out, err = run(capsys, "insert", grid6, "3/2", "1", "-o", out_path)
    assert code == 0 and not err
    assert "inserted (5, 4) at (s, t) = (3/2, 1)" in out and "36 -> 39" in out
    new = tsplines.read(out_path)
    assert len(new) == 39
    same_surface(tsplines.read(grid6), new)
    assert grid6.read_bytes() == before
    assert (os.stat(out_path).st_mode & 0o777) == default_mode()
    assert sorted(os.listdir(tmp_path)) == ["grid6.json", "out.json"]  # no temporary left
    # the name of the document is kept
    assert json.loads(out_path.read_text())["name"] == "grid6"


def test_insert_json_direction_and_knot_line(capsys, tmp_path, grid6):
    code, out, _ = run(capsys, "insert", grid6, "1.5", "1", "--direction", "+t", "-o",
                       tmp_path / "a.json", "--json")
    assert code == 0
    r = json.loads(out)
    assert r["inserted"] == [{"index": [5, 4], "knots": ["3/2", "1"]}]
    assert r["control_points_after"] == len(tsplines.read(tmp_path / "a.json"))
    code, out, _ = run(capsys, "insert", grid6, "1/2", "0", "--knot-line", "s", "-o",
                       tmp_path / "b.json")
    assert code == 0
    b = tsplines.read(tmp_path / "b.json")
    assert len(b) == 36 + 6
    same_surface(tsplines.read(grid6), b)


def test_insert_not_possible_exits_1_and_writes_nothing(capsys, tmp_path, grid6):
    files = snapshot(tmp_path)
    for s, t in (("1", "1"), ("1.5", "1.5"), ("0", "1")):  # vertex, inside a face, boundary
        code, _, err = run(capsys, "insert", grid6, s, t, "-o", tmp_path / "out.json")
        assert_error(err, code, 1)
    assert snapshot(tmp_path) == files


def test_insert_refuses_to_overwrite_without_force(capsys, tmp_path, grid6):
    files = snapshot(tmp_path)
    code, _, err = run(capsys, "insert", grid6, "1.5", "1", "-o", grid6)
    assert_error(err, code, 2)
    assert "--in-place" in err
    assert snapshot(tmp_path) == files
    other = tmp_path / "other.json"
    other.write_text("keep me")
    code, _, err = run(capsys, "insert", grid6, "1.5", "1", "-o", other)
    assert_error(err, code, 2)
    assert "--force" in err and other.read_text() == "keep me"
    code, _, _ = run(capsys, "insert", grid6, "1.5", "1", "-o", other, "--force")
    assert code == 0 and len(tsplines.read(other)) == 39


def test_insert_in_place(capsys, grid6):
    original = tsplines.read(grid6)
    code, out, _ = run(capsys, "insert", grid6, "1.5", "1", "--in-place")
    assert code == 0
    new = tsplines.read(grid6)
    assert len(new) == 39
    same_surface(original, new)
    code, _, err = run(capsys, "insert", grid6, "1.5", "1")
    assert_error(err, code, 2)
    assert "-o" in err


# ---------------------------------------------------------------------- remove
def test_remove_removable_point(capsys, tmp_path, refined):
    out_path = tmp_path / "out.json"
    code, out, err = run(capsys, "remove", refined, "--at", "3/2,1", "-o", out_path)
    assert code == 0 and not err
    assert "removable: (5, 4)" in out and "residue norm" in out and "deviation bound" in out
    # the removal cascades: the stem's end on the boundary and its partner go too
    assert "39 -> 36" in out and "removed:" in out
    new = tsplines.read(out_path)
    assert len(new) == 36 and new.tmesh == bspline(6).tmesh
    same_surface(tsplines.read(refined), new)


def test_remove_json_and_check_only(capsys, tmp_path, refined):
    files = snapshot(tmp_path)
    code, out, err = run(capsys, "remove", refined, "--anchor", "5,4", "--json")
    assert code == 0 and not err
    r = json.loads(out)
    assert r["removable"] is True and r["reason"] is None
    assert r["residue_norm"] < 1e-12 and 0 <= r["deviation_bound"] < 1e-14
    assert r["added"] == [] and r["topology"] in r["candidates"]
    assert r["output"] is None
    assert snapshot(tmp_path) == files  # nothing written without -o


def test_remove_not_removable(capsys, tmp_path, grid6):
    files = snapshot(tmp_path)
    code, out, err = run(capsys, "remove", grid6, "--at", "1,1", "-o", tmp_path / "out.json")
    assert code == 1 and err == ""  # an answer, not an error: the report is on stdout
    assert "not removable" in out and "reason:" in out
    code, out, _ = run(capsys, "remove", grid6, "--at", "1,1", "--json")
    r = json.loads(out)
    assert code == 1 and r["removable"] is False and "residue" in r["reason"]
    assert r["residue_norm"] > 1e-3 and r["deviation_bound"] is None  # inf
    # with a large tolerance it is removable (approximately), with a deviation bound
    code, out, _ = run(capsys, "remove", grid6, "--at", "1,1", "--tol", "1e6", "--json")
    r = json.loads(out)
    assert code == 0 and r["removable"] and r["deviation_bound"] > 0
    half = r["deviation_bound"] / 2
    code, out, _ = run(capsys, "remove", grid6, "--at", "1,1", "--tol", half, "--json")
    r2 = json.loads(out)
    if code == 1:
        assert "exceeds tol" in r2["reason"]
    else:  # the cascade's variant that keeps the bare boundary stub, within the tolerance
        assert r2["removable"] and r2["deviation_bound"] <= half
        assert len(r2["removed"]) < len(r["removed"])
    # a corner anchor: not removable, with the reason
    code, out, _ = run(capsys, "remove", grid6, "--anchor", "2,2")
    assert code == 1 and "corner" in out
    assert snapshot(tmp_path) == files


@pytest.mark.parametrize("args, code", [
    (["--anchor", "1,1"], 2),               # not an anchor
    (["--anchor", "x"], 2),                 # malformed
    (["--at", "3/2,0"], 2),                 # two anchors share the knot values
    (["--at", "9,9"], 2),                   # no anchor there
    ([], 2),                                # nothing selected
    (["--anchor", "5,4", "--tol", "-1"], 2),
    (["--anchor", "5,4", "--topology", "nonsense"], 2),
])
def test_remove_bad_selection(capsys, refined, args, code):
    got, _, err = run(capsys, "remove", refined, *args)
    assert_error(err, got, code)


def test_remove_with_a_topology_that_does_not_apply(capsys, refined):
    code, out, err = run(capsys, "remove", refined, "--anchor", "5,4", "--topology",
                         "drop-vertical")
    assert code == 1 and not err
    assert "not removable" in out and "does not apply" in out
    code, out, _ = run(capsys, "remove", refined, "--anchor", "5,4", "--topology", "drop-stem")
    assert code == 0 and "topology:        drop-stem" in out


def test_remove_group(capsys, tmp_path, refined):
    # the stem (5, 4) and its end points (5, 2), (5, 3) together
    code, out, _ = run(capsys, "remove", refined, "-a", "5,4", "-a", "5,3", "-a", "5,2",
                       "-o", tmp_path / "g.json", "--json")
    r = json.loads(out)
    assert code == (0 if r["removable"] else 1)
    if r["removable"]:
        g = tsplines.read(tmp_path / "g.json")
        assert len(g) == 36
        same_surface(tsplines.read(refined), g)


# ---------------------------------------------------------------------- simplify
@pytest.mark.parametrize("strategy", ["sweep", "worklist"])
def test_simplify(capsys, tmp_path, line5, strategy):
    out_path = tmp_path / "out.json"
    code, out, err = run(capsys, "simplify", line5, "--strategy", strategy, "-o", out_path)
    assert code == 0 and not err  # stderr is no terminal: no progress bar
    assert "30 -> 25 control points" in out
    assert "round" in out and ("sweep 1" in out or "worklist 1" in out)  # the table
    new = tsplines.read(out_path)
    assert len(new) == 25
    same_surface(tsplines.read(line5), new)


def test_simplify_json_and_plot(capsys, tmp_path, line5):
    out_path, pic = tmp_path / "out.json", tmp_path / "ba.png"
    code, out, err = run(capsys, "simplify", line5, "--strategy", "sweep", "-o", out_path,
                         "--plot", pic, "--json")
    assert code == 0 and not err
    r = json.loads(out)
    assert r["control_points_before"] == 30 and r["control_points_after"] == 25
    assert len(r["removed"]) == 5 and 0 <= r["deviation_bound"] < 1e-13
    assert r["max_deviation"] < 1e-12
    assert [x["name"] for x in r["rounds"]][0] == "sweep 1"
    assert sum(x["removed"] for x in r["rounds"]) == 5
    png_ok(pic, (1400, 720))


def test_simplify_progress_bar_on_a_terminal(capsys, monkeypatch, tmp_path, line5):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    code, out, err = run(capsys, "simplify", line5, "--strategy", "sweep", "-o",
                         tmp_path / "a.json")
    assert code == 0
    assert "checked" in err and "removed" in err and "sweep" in err
    # --quiet: no bar, no table
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    code, out, err = run(capsys, "simplify", line5, "--strategy", "sweep", "-o",
                         tmp_path / "b.json", "--quiet")
    assert code == 0 and err == "" and "checked" not in out
    assert "30 -> 25" in out


def test_simplify_progress_forced_and_suppressed(capsys, tmp_path, line5):
    code, _, err = run(capsys, "simplify", line5, "--strategy", "sweep", "-o",
                       tmp_path / "a.json", "--progress")
    assert code == 0 and "checked" in err
    code, _, err = run(capsys, "simplify", line5, "--strategy", "sweep", "-o",
                       tmp_path / "b.json", "--progress", "--quiet")
    assert code == 0 and err == ""


def test_simplify_tolerance(capsys, tmp_path, grid6):
    code, out, _ = run(capsys, "simplify", grid6, "--strategy", "sweep", "--tol", "0.5",
                       "-o", tmp_path / "a.json", "--json")
    r = json.loads(out)
    assert code == 0 and r["tol"] == 0.5
    assert r["deviation_bound"] <= 0.5 and r["max_deviation"] <= r["deviation_bound"] + 1e-12
    assert r["control_points_after"] < 36


# ---------------------------------------------------------------------- plot
@pytest.mark.parametrize("kind, space", [("preimage", "index"), ("preimage", "parameter"),
                                         ("surface", None)])
def test_plot_png_has_the_requested_size(capsys, tmp_path, kind, space):
    path = example(tmp_path, "t_junctions")
    pic = tmp_path / "p.png"
    args = ["plot", path, "-o", pic, "--kind", kind, "--size", "640x480"]
    if space:
        args += ["--space", space]
    code, out, err = run(capsys, *args)
    assert code == 0 and not err and "wrote" in out
    png_ok(pic, (640, 480))


def test_plot_svg_json_and_force(capsys, tmp_path):
    import xml.etree.ElementTree as ET
    path = example(tmp_path, "non_as")
    pic = tmp_path / "p.svg"
    code, out, _ = run(capsys, "plot", path, "-o", pic, "--extensions", "--json")
    assert code == 0
    assert json.loads(out) == {"file": str(path), "output": str(pic), "kind": "preimage",
                               "space": "index", "size": [800, 720], "dpi": 100}
    root = ET.parse(pic).getroot()
    assert root.tag.endswith("svg")
    before = pic.read_bytes()
    code, _, err = run(capsys, "plot", path, "-o", pic)
    assert_error(err, code, 2)
    assert pic.read_bytes() == before
    code, _, _ = run(capsys, "plot", path, "-o", pic, "--force", "--kind", "surface")
    assert code == 0 and pic.read_bytes() != before


@pytest.mark.parametrize("args", [["--size", "12"], ["--size", "axb"], ["--kind", "x"],
                                  ["--kind", "surface", "--space", "index"]])
def test_plot_usage_errors(capsys, tmp_path, args):
    path = example(tmp_path, "tensor_grid")
    files = snapshot(tmp_path)
    code, _, err = run(capsys, "plot", path, "-o", tmp_path / "p.png", *args)
    assert_error(err, code, 2)
    assert snapshot(tmp_path) == files


# ---------------------------------------------------------------------- export
meshio = pytest.importorskip("meshio")


def read_mesh(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return meshio.read(path)


@pytest.mark.parametrize("ext, extra", [("obj", []), ("stl", ["--ascii"]), ("stl", []),
                                        ("ply", []), ("vtu", []), ("vtk", [])])
def test_export_meshes(capsys, tmp_path, ext, extra):
    from tsplines.export import tessellate
    path = example(tmp_path, "t_junctions")
    surface = tsplines.read(path)
    out_path = tmp_path / f"s.{ext}"
    code, out, err = run(capsys, "export", path, "-o", out_path, "--resolution", "3", *extra)
    assert code == 0 and not err
    mesh = tessellate(surface, 3)
    data = read_mesh(out_path)
    assert len(data.cells_dict["triangle"]) == mesh.n_triangles
    atol = 1e-6 if (ext == "stl" and not extra) else 1e-12  # binary STL is float32
    if ext == "stl":  # meshio merges STL vertices
        from scipy.spatial import cKDTree
        dist, _ = cKDTree(mesh.points).query(data.points)
        assert dist.max() <= atol * 10
    else:
        np.testing.assert_allclose(data.points, mesh.points, rtol=0, atol=atol)
        np.testing.assert_allclose(data.points, surface.evaluate(mesh.params), rtol=0, atol=1e-12)
    assert f"{mesh.n_triangles} triangles" in out


def test_export_iga(capsys, tmp_path):
    from tsplines.bezier import bezier_extraction
    from tsplines.export import read_iga
    path = example(tmp_path, "rational")
    surface = tsplines.read(path)
    out_path = tmp_path / "s.iga"
    code, out, _ = run(capsys, "export", path, "-o", out_path, "--json")
    assert code == 0
    r = json.loads(out)
    data = read_iga(out_path)
    ext = bezier_extraction(surface)
    assert r["elements"] == len(data.elements) == len(ext.elements)
    assert len(data.nodes) == len(surface)
    rng = np.random.default_rng(0)
    for e in ext.elements[::7]:
        uv = rng.random((3, 2))
        got = data.evaluate(e.index, 2 * uv - 1)
        np.testing.assert_allclose(got, surface.evaluate(e.to_parameter(uv)), rtol=0, atol=1e-12)


def test_export_3dm(capsys, tmp_path):
    rhino3dm = pytest.importorskip("rhino3dm")
    from tsplines.bezier import bezier_extraction
    path = example(tmp_path, "t_junctions")
    surface = tsplines.read(path)
    out_path = tmp_path / "s.3dm"
    code, out, _ = run(capsys, "export", path, "-o", out_path)
    assert code == 0
    objs = list(rhino3dm.File3dm.Read(str(out_path)).Objects)
    ext = bezier_extraction(surface)
    assert len(objs) == len(ext.elements)
    for obj, e in list(zip(objs, ext.elements))[::9]:
        st = e.to_parameter([0.3, 0.6])
        p = obj.Geometry.PointAt(*st)
        np.testing.assert_allclose([p.X, p.Y, p.Z], surface.evaluate(st), rtol=0, atol=1e-12)
    code, _, err = run(capsys, "export", path, "-o", tmp_path / "one.3dm", "--single-nurbs")
    assert_error(err, code, 2)
    assert "tensor-product grid" in err


@pytest.mark.parametrize("args", [["--ascii"], ["--single-nurbs"], ["--resolution", "0"],
                                  ["--in-place"], ["--resolution", "x"]])
def test_export_usage_errors(capsys, tmp_path, args):
    path = example(tmp_path, "tensor_grid")
    files = snapshot(tmp_path)
    code, _, err = run(capsys, "export", path, "-o", tmp_path / "s.obj", *args)
    assert_error(err, code, 2)
    assert snapshot(tmp_path) == files


# ---------------------------------------------------------------------- convert
def test_convert_3dm_to_json(capsys, tmp_path, grid6):
    pytest.importorskip("rhino3dm")
    from tsplines.export import write_3dm
    surface = tsplines.read(grid6)
    nurbs = tmp_path / "patch.3dm"
    write_3dm(surface, nurbs, as_elements=False)
    out_path = tmp_path / "patch.json"
    code, out, err = run(capsys, "convert", nurbs, out_path)
    assert code == 0 and not err and "36 control points" in out
    back = tsplines.read(out_path)
    same_surface(surface, back)
    assert json.loads(out_path.read_text())["name"] == "patch"
    # several surfaces: --index chooses one
    many = tmp_path / "many.3dm"
    write_3dm(surface, many)  # 9 Bezier patches
    code, _, err = run(capsys, "convert", many, tmp_path / "x.json")
    assert_error(err, code, 2)
    assert "--index" in err
    code, out, _ = run(capsys, "convert", many, tmp_path / "x.json", "--index", "4", "--json")
    assert code == 0 and json.loads(out)["control_points"] == 16
    code, _, err = run(capsys, "convert", many, tmp_path / "y.json", "--index", "9")
    assert_error(err, code, 2)


def test_convert_json_to_json(capsys, tmp_path):
    path = example(tmp_path, "rational")
    out_path = tmp_path / "copy.json"
    code, _, _ = run(capsys, "convert", path, out_path, "--name", "renamed")
    assert code == 0
    same_surface(tsplines.read(path), tsplines.read(out_path), tol=0)
    doc = json.loads(out_path.read_text())
    assert doc["name"] == "renamed" and doc["description"]


@pytest.mark.parametrize("target, fragment", [("out.obj", "export"), ("out.txt", "unknown"),
                                              ("rational.json", "input file")])
def test_convert_bad_targets(capsys, tmp_path, target, fragment):
    path = example(tmp_path, "rational")
    files = snapshot(tmp_path)
    code, _, err = run(capsys, "convert", path, tmp_path / target)
    assert_error(err, code, 2)
    assert fragment in err
    assert snapshot(tmp_path) == files


def test_convert_unreadable_3dm(capsys, tmp_path):
    pytest.importorskip("rhino3dm")
    bad = tmp_path / "bad.3dm"
    bad.write_bytes(b"not a rhino file at all")
    code, _, err = run(capsys, "convert", bad, tmp_path / "x.json")
    assert_error(err, code, 2)
    assert not (tmp_path / "x.json").exists()


# ---------------------------------------------------------------------- bad input, all commands
def command_args(name, src, out_dir):
    """A valid invocation of command ``name`` reading ``src`` and writing into ``out_dir``."""
    return {
        "info": ["info", src],
        "evaluate": ["evaluate", src, "--grid", "3"],
        "insert": ["insert", src, "3/2", "1", "-o", out_dir / "out.json"],
        "remove": ["remove", src, "--anchor", "5,4", "-o", out_dir / "out.json"],
        "simplify": ["simplify", src, "--strategy", "sweep", "-o", out_dir / "out.json"],
        "fit": ["fit", src, "--tol", "0.1", "-o", out_dir / "out.json"],
        "plot": ["plot", src, "-o", out_dir / "out.png"],
        "export": ["export", src, "-o", out_dir / "out.obj"],
        "convert": ["convert", src, out_dir / "out.json"],
    }[name]


def bad_inputs(tmp_path, grid6):
    text = grid6.read_text()
    cases = {}
    cases["missing"] = tmp_path / "missing.json"
    p = tmp_path / "truncated.json"
    p.write_text(text[: len(text) // 2])
    cases["truncated"] = p
    p = tmp_path / "garbage.json"
    p.write_bytes(b"\xff\xfe not json")
    cases["garbage"] = p
    cases["invalid_mesh"] = invalid_mesh_file(tmp_path, grid6)
    p = tmp_path / "surface.txt"
    p.write_text(text)
    cases["unknown_format"] = p
    cases["directory"] = tmp_path
    return cases


@pytest.mark.parametrize("name", COMMANDS)
@pytest.mark.parametrize("case", ["missing", "truncated", "garbage", "invalid_mesh",
                                  "unknown_format", "directory"])
def test_bad_input(capsys, tmp_path, grid6, name, case):
    src = bad_inputs(tmp_path, grid6)[case]
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    files = snapshot(tmp_path)
    code, _, err = run(capsys, *command_args(name, src, out_dir))
    assert_error(err, code, 2)
    assert snapshot(tmp_path) == files


@pytest.mark.parametrize("name", [c for c in COMMANDS if c not in ("info", "evaluate")])
def test_missing_output_directory(capsys, tmp_path, refined, name):
    files = snapshot(tmp_path)
    code, _, err = run(capsys, *command_args(name, refined, tmp_path / "no" / "such"))
    assert_error(err, code, 2)
    assert "does not exist" in err
    assert snapshot(tmp_path) == files


@pytest.mark.parametrize("name, target", [("insert", "out.obj"), ("simplify", "out.png"),
                                          ("plot", "out.gif"), ("export", "out.xyz"),
                                          ("remove", "out.stl")])
def test_unknown_output_format(capsys, tmp_path, refined, name, target):
    files = snapshot(tmp_path)
    args = [str(a) for a in command_args(name, refined, tmp_path)]
    args[args.index(str(tmp_path / ("out.png" if name == "plot" else
                                    "out.obj" if name == "export" else "out.json")))] = \
        str(tmp_path / target)
    code, _, err = run(capsys, *args)
    assert_error(err, code, 2)
    assert "unknown" in err and "format" in err
    assert snapshot(tmp_path) == files


# ---------------------------------------------------------------------- write failures
ENOSPC = OSError(errno.ENOSPC, "No space left on device")


def fail_json_midway(monkeypatch):
    from tsplines.io import json_format
    original = json_format._chunks

    def chunks(doc):
        for k, chunk in enumerate(original(doc)):
            if k == 3:
                raise ENOSPC
            yield chunk
    monkeypatch.setattr(json_format, "_chunks", chunks)


class _FullFile:
    """A file that takes half of the first write, then reports a full disk."""

    def __init__(self, f):
        self._f = f

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()
        return False

    def write(self, data):
        self._f.write(data[: len(data) // 2])
        self._f.flush()
        raise ENOSPC

    def __getattr__(self, name):
        return getattr(self._f, name)


def fail_open_midway(monkeypatch, module):
    real_open = builtins.open

    def full_open(file, mode="r", *args, **kwargs):
        f = real_open(file, mode, *args, **kwargs)
        return _FullFile(f) if "w" in mode else f
    monkeypatch.setattr(module, "open", full_open, raising=False)


def fail_savefig_midway(monkeypatch):
    from matplotlib.figure import Figure

    def savefig(self, fname, *args, **kwargs):
        with builtins.open(fname, "wb") as fh:
            fh.write(b"\x89PNG\r\n")
        raise ENOSPC
    monkeypatch.setattr(Figure, "savefig", savefig)


@pytest.mark.parametrize("name", ["insert", "remove", "simplify", "convert", "plot",
                                  "export-obj", "export-stl", "export-iga", "in-place"])
def test_disk_full_leaves_no_partial_file(capsys, monkeypatch, tmp_path, refined, name):
    from tsplines.export import iga, mesh_formats
    args = {
        "insert": ["insert", refined, "1", "3/2", "-o", tmp_path / "out.json"],
        "remove": ["remove", refined, "--anchor", "5,4", "-o", tmp_path / "out.json"],
        "simplify": ["simplify", refined, "--strategy", "sweep", "-o", tmp_path / "out.json"],
        "convert": ["convert", refined, tmp_path / "out.json"],
        "plot": ["plot", refined, "-o", tmp_path / "out.png"],
        "export-obj": ["export", refined, "-o", tmp_path / "out.obj"],
        "export-stl": ["export", refined, "-o", tmp_path / "out.stl"],
        "export-iga": ["export", refined, "-o", tmp_path / "out.iga"],
        "in-place": ["insert", refined, "1", "3/2", "--in-place"],
    }[name]
    if name == "plot":
        fail_savefig_midway(monkeypatch)
    elif name.startswith("export-"):
        fail_open_midway(monkeypatch, iga if name == "export-iga" else mesh_formats)
    else:
        fail_json_midway(monkeypatch)
    files = snapshot(tmp_path)
    code, _, err = run(capsys, *args)
    assert_error(err, code, 3)
    assert "No space left on device" in err and ".tmp" not in err
    assert snapshot(tmp_path) == files  # input untouched, no partial output, no temp files


def test_simplify_plot_failure_leaves_neither_output(capsys, monkeypatch, tmp_path, line5):
    fail_savefig_midway(monkeypatch)
    files = snapshot(tmp_path)
    code, _, err = run(capsys, "simplify", line5, "--strategy", "sweep", "-o",
                       tmp_path / "out.json", "--plot", tmp_path / "ba.png")
    assert_error(err, code, 3)
    assert snapshot(tmp_path) == files


@pytest.mark.parametrize("name", ["insert", "export"])
def test_unwritable_directory(capsys, monkeypatch, tmp_path, refined, name):
    import tempfile

    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")
    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    files = snapshot(tmp_path)
    args = {"insert": ["insert", refined, "1", "3/2", "-o", tmp_path / "out.json"],
            "export": ["export", refined, "-o", tmp_path / "out.ply"]}[name]
    code, _, err = run(capsys, *args)
    assert_error(err, code, 3)
    assert "Permission denied" in err
    assert snapshot(tmp_path) == files


def test_internal_error_is_one_line(capsys, monkeypatch, tmp_path, refined):
    from tsplines.cli import info

    def boom(doc):
        raise ZeroDivisionError("oops")
    monkeypatch.setattr(info, "_report", boom)
    code, _, err = run(capsys, "info", refined)
    assert_error(err, code, 4)
    assert "internal error" in err and "oops" in err


def test_interrupt_writes_nothing(capsys, monkeypatch, tmp_path, line5):
    import sys
    simplify_module = sys.modules["tsplines.simplification"]

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(simplify_module, "simplify", interrupted)
    files = snapshot(tmp_path)
    code, _, err = run(capsys, "simplify", line5, "-o", tmp_path / "out.json")
    assert_error(err, code, 130)
    assert snapshot(tmp_path) == files


# ---------------------------------------------------------------------- found by trying (issue 11)
WRITERS = [c for c in COMMANDS if c not in ("info", "evaluate")]


def overflowing_files(tmp_path):
    """Files whose numbers are fine JSON but cannot be evaluated in floats."""
    doc = json.loads(tsplines.io.example_path("tensor_grid").read_text())
    cases = {}
    d = json.loads(json.dumps(doc))
    d["knots"]["s"][-4:] = ["1" + "0" * 400] * 4
    cases["huge_knot"] = (d, "knots.s[8]: knot value about 1e400 is too large")
    d = json.loads(json.dumps(doc))
    d["knots"]["t"][-4:] = [f"{10 ** 400}/7"] * 4
    cases["huge_fraction"] = (d, "knots.t[7]: knot value about 1e399 is too large")
    d = json.loads(json.dumps(doc))
    d["control_points"][7]["point"][2] = -1.7e308
    cases["huge_point"] = (d, "control_points[7].point: anchor")
    d = json.loads(json.dumps(doc))
    for c in d["control_points"]:
        c["weight"] = 1e307
    cases["huge_weight"] = (d, "control_points[0].weight: anchor")
    out = {}
    for name, (d, fragment) in cases.items():
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(d))
        out[name] = (path, fragment)
    return out


@pytest.mark.parametrize("case", ["huge_knot", "huge_fraction", "huge_point", "huge_weight"])
@pytest.mark.parametrize("name", COMMANDS)
def test_numbers_too_large_for_floats(capsys, tmp_path, name, case):
    """Before: evaluate crashed with OverflowError (exit 4) on the knots and printed NaN
    (exit 0) for the point; now every command refuses the file when reading (exit 2)."""
    path, fragment = overflowing_files(tmp_path)[case]
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    files = snapshot(tmp_path)
    code, out, err = run(capsys, *command_args(name, path, out_dir))
    assert_error(err, code, 2)
    assert f"{path}: {fragment}" in err, err
    assert "nan" not in out.lower()
    assert snapshot(tmp_path) == files


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "-1e-9", "1e3x", "", "NaN"])
@pytest.mark.parametrize("name", ["remove", "simplify"])
def test_tol_must_be_finite_and_non_negative(capsys, monkeypatch, tmp_path, refined, name, value):
    """Before: --tol nan/inf reached the library and exited 1 ("not possible"); now a
    usage error (exit 2), before the file is read."""
    from tsplines.cli import remove as remove_cmd, simplify as simplify_cmd
    module = remove_cmd if name == "remove" else simplify_cmd
    read = []
    monkeypatch.setattr(module, "load", lambda *a: read.append(a))
    files = snapshot(tmp_path)
    args = {"remove": ["remove", refined, "--anchor", "5,4", "-o", tmp_path / "out.json"],
            "simplify": ["simplify", refined, "-o", tmp_path / "out.json"]}[name]
    code, _, err = run(capsys, *args, f"--tol={value}")
    assert_error(err, code, 2)
    assert "Invalid value for '--tol'" in err and "finite number >= 0" in err or \
        "expected a number" in err, err
    assert read == [] and snapshot(tmp_path) == files


def test_tol_accepts_finite_numbers(capsys, tmp_path, refined):
    code, out, err = run(capsys, "remove", refined, "--anchor", "5,4", "--tol", "1e-3", "--json")
    assert code == 0 and json.loads(out)["removable"], err


def test_unreadable_input(capsys, monkeypatch, tmp_path, refined):
    import pathlib

    def refuse(self):
        raise PermissionError(errno.EACCES, "Permission denied")
    monkeypatch.setattr(pathlib.Path, "read_bytes", refuse)
    files = snapshot(tmp_path)
    code, _, err = run(capsys, "info", refined)
    assert_error(err, code, 2)
    assert f"{refined}: permission denied" in err
    assert snapshot(tmp_path) == files


def _unwritable_dir():
    """A real directory that refuses new files even for root (sysfs), or None."""
    import tempfile
    folder = "/sys"
    if not os.path.isdir(folder):
        return None
    try:
        fd, probe = tempfile.mkstemp(dir=folder)
    except OSError:
        return folder
    os.close(fd)
    os.remove(probe)
    return None


@pytest.mark.parametrize("how", ["simulated", "real"])
@pytest.mark.parametrize("name", WRITERS)
def test_unwritable_output_fails_before_the_work(capsys, monkeypatch, tmp_path, refined, name, how):
    """Before: a 30 s simplify failed at the end with "Permission denied"; now the output
    directory is tried first (exit 3, as every write failure), nothing is read or computed."""
    import importlib
    import tempfile
    module = importlib.import_module(f"tsplines.cli.{name}")
    read = []
    monkeypatch.setattr(module, "load", lambda *a: read.append(a))
    if how == "real":
        folder = _unwritable_dir()
        if folder is None:
            pytest.skip("no directory that refuses new files")
        out_dir = __import__("pathlib").Path(folder)
    else:
        out_dir = tmp_path / "locked"
        out_dir.mkdir()
        real_mkstemp = tempfile.mkstemp

        def mkstemp(*args, dir=None, **kwargs):
            if dir is not None and os.path.abspath(dir) == str(out_dir):
                raise PermissionError(errno.EACCES, "Permission denied")
            return real_mkstemp(*args, dir=dir, **kwargs)
        monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    files = snapshot(tmp_path)
    code, _, err = run(capsys, *command_args(name, refined, out_dir))
    assert_error(err, code, 3)
    assert "Permission denied" in err and f"in directory {out_dir}" in err, err
    assert read == []
    assert snapshot(tmp_path) == files


def test_simplify_plot_checked_before_the_work(capsys, monkeypatch, tmp_path, line5):
    import tempfile
    from tsplines.cli import simplify as simplify_cmd
    locked = tmp_path / "locked"
    locked.mkdir()
    real_mkstemp = tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and os.path.abspath(dir) == str(locked):
            raise PermissionError(errno.EACCES, "Permission denied")
        return real_mkstemp(*args, dir=dir, **kwargs)
    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    read = []
    monkeypatch.setattr(simplify_cmd, "load", lambda *a: read.append(a))
    files = snapshot(tmp_path)
    code, _, err = run(capsys, "simplify", line5, "-o", tmp_path / "out.json",
                       "--plot", locked / "ba.png")
    assert_error(err, code, 3)
    assert f"cannot write {locked / 'ba.png'}" in err and read == []
    assert snapshot(tmp_path) == files


@pytest.mark.parametrize("name", WRITERS)
def test_output_parent_is_a_file(capsys, tmp_path, refined, name):
    files = snapshot(tmp_path)
    code, _, err = run(capsys, *command_args(name, refined, refined))
    assert_error(err, code, 2)
    assert f"{refined} is not a directory" in err
    assert snapshot(tmp_path) == files


# Ctrl-C: one line, exit 130, no traceback; outputs already moved into place stay complete
@pytest.mark.parametrize("name", COMMANDS)
def test_interrupt_while_reading(capsys, monkeypatch, tmp_path, refined, name):
    from tsplines.io import json_format

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(json_format, "read_document", interrupted)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    files = snapshot(tmp_path)
    code, out, err = run(capsys, *command_args(name, refined, out_dir))
    assert_error(err, code, 130)
    assert err.strip() == f"tsplines {name}: error: interrupted; no output was written"
    assert snapshot(tmp_path) == files


def test_interrupt_while_writing_leaves_no_temporary_file(capsys, monkeypatch, tmp_path, line5):
    from tsplines.io import json_format
    original = json_format._chunks

    def chunks(doc):
        for k, chunk in enumerate(original(doc)):
            if k == 3:
                raise KeyboardInterrupt
            yield chunk
    monkeypatch.setattr(json_format, "_chunks", chunks)
    files = snapshot(tmp_path)
    code, _, err = run(capsys, "simplify", line5, "--strategy", "sweep", "-o", tmp_path / "out.json")
    assert_error(err, code, 130)
    assert "no output was written" in err
    assert snapshot(tmp_path) == files


def test_interrupt_after_the_first_of_two_outputs(capsys, monkeypatch, tmp_path, line5):
    """simplify -o OUT --plot PIC: Ctrl-C between the two moves into place. OUT is in
    place and complete (it reads back as the simplified surface), PIC is not written, no
    temporary file is left, and the message says so."""
    pytest.importorskip("matplotlib")
    real_replace = os.replace
    out, pic = tmp_path / "out.json", tmp_path / "ba.png"
    moved = []

    def replace(src, dst, *args, **kwargs):
        if os.fspath(dst) == str(pic):  # the second move into place
            raise KeyboardInterrupt
        real_replace(src, dst, *args, **kwargs)
        moved.append(os.fspath(dst))
    monkeypatch.setattr(os, "replace", replace)
    code, _, err = run(capsys, "simplify", line5, "--strategy", "sweep", "-o", out, "--plot", pic)
    monkeypatch.undo()
    assert_error(err, code, 130)
    assert err.strip() == (f"tsplines simplify: error: interrupted after writing {out} "
                           "(complete); nothing else was written")
    assert str(out) in moved
    assert sorted(os.listdir(tmp_path)) == ["line5.json", "out.json"]  # no .tmp, no ba.png
    expected = tsplines.simplify(tsplines.read(line5), strategy="sweep").surface
    got = tsplines.read(out)
    assert len(got) == len(expected) == 25
    same_surface(got, tsplines.read(line5))


def test_interrupt_while_importing_click(capsys, monkeypatch):
    real_import = builtins.__import__

    def importing(name, *args, **kwargs):
        if name == "click":
            raise KeyboardInterrupt
        return real_import(name, *args, **kwargs)
    monkeypatch.setattr(builtins, "__import__", importing)
    code = main(["info", "x.json"])
    err = capsys.readouterr().err
    assert code == 130 and "Traceback" not in err
    assert err.strip() == "tsplines info: error: interrupted; no output was written"


def _launcher():
    try:
        import _tsplines_cli
    except ImportError:  # an installation from before the launcher: use the source tree
        sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir, "src"))
        import _tsplines_cli
    return _tsplines_cli


def test_launcher_interrupted_while_importing_the_package(capsys, monkeypatch):
    """The console script imports numpy and scipy (through tsplines) inside the launcher,
    so a Ctrl-C there is one line and 130 too."""
    launcher = _launcher()
    real_import = builtins.__import__

    def importing(name, *args, **kwargs):
        if name == "tsplines.cli":
            raise KeyboardInterrupt
        return real_import(name, *args, **kwargs)
    monkeypatch.setattr(builtins, "__import__", importing)
    with pytest.raises(SystemExit) as info:
        launcher.entry_point()
    err = capsys.readouterr().err
    assert info.value.code == 130 and "Traceback" not in err
    assert err.strip() == "tsplines: error: interrupted; no output was written"


def test_launcher_runs_the_tool(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(sys, "argv", ["tsplines", "info", str(tmp_path / "missing.json")])
    with pytest.raises(SystemExit) as info:
        _launcher().entry_point()
    assert info.value.code == 2
    assert_error(capsys.readouterr().err, 2, 2)


def test_console_script_is_the_launcher():
    import tomllib
    root = os.path.join(os.path.dirname(__file__), os.pardir)
    with open(os.path.join(root, "pyproject.toml"), "rb") as fh:
        project = tomllib.load(fh)
    assert project["project"]["scripts"]["tsplines"] == "_tsplines_cli:entry_point"
    assert "_tsplines_cli" in project["tool"]["setuptools"]["py-modules"]
