"""Destinations a user may give: a symlink, the current folder, "..", a file in the way.

Through the CLI in subprocesses (issue "every way a run ends", part 5).
"""
import subprocess
import sys


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "quadsym.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_an_out_dir_that_is_a_symlink_is_written_through(tmp_path):
    (tmp_path / "target").mkdir()
    (tmp_path / "link").symlink_to("target")
    res = _run("export-c", "--out-dir", "link", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "link").is_symlink() and (tmp_path / "target" / "manifest.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "target"]    # nothing stale
    again = _run("export-c", "--out-dir", "link", cwd=tmp_path)                 # replaces the set
    assert again.returncode == 0 and (tmp_path / "link").is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "target"]


def test_the_current_folder_or_an_ancestor_is_refused_before_any_work(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    for dest, what in ((".", "is the current folder"), ("foo/..", "is the current folder"),
                       ("..", "is a folder that contains the current folder")):
        res = _run("export-c", "--out-dir", dest, cwd=sub)
        assert res.returncode == 2, res.stderr
        assert res.stderr.strip().splitlines() == [
            f"quadsym export-c: error: out-dir {dest}: {what} "
            f"({sub if what.endswith('current folder') and 'contains' not in what else tmp_path}); "
            "a new set replaces its destination whole, so choose another folder"]
    assert sorted(p.name for p in sub.iterdir()) == []          # no stray foo
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sub"]


def test_a_file_where_a_folder_should_be_is_named(tmp_path):
    (tmp_path / "afile").write_text("x")
    res = _run("simulate", "--duration", "0.01", "--out", "afile/x.csv", cwd=tmp_path)
    assert res.returncode == 2
    assert res.stderr.strip().endswith(f"{tmp_path / 'afile'} is a file, not a directory")
