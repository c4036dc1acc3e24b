"""Output safety: tunedimpact replaces or deletes only what it wrote, checks every output path
before it computes anything, replaces atomically and writes files with the user's umask.

Each check runs the real command in a subprocess, in a temporary tree that holds a user's
file which must survive.
"""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tunedimpact.outputs import MANIFEST, OutputError, check_folder, check_store, store_marker

#: A study of 2 x 3 points (a second or so).
SMALL_SPEC = (
    'analysis = "modes"\n[parameters]\nalpha = 0.84\ndelta = 0.67\n'
    "[grid]\nmass_ratio = [0.012, 0.024]\nsigma = [0.1, 0.2, 0.3]\n"
)
#: 200 blocks of 2 points: a few seconds on one core.
SLOW_SPEC = (
    'analysis = "modes"\n[parameters]\nalpha = 0.84\ndelta = 0.67\n'
    "[grid]\nmass_ratio = {start = 0.001, stop = 0.03, num = 10}\n"
    "sigma = {start = 0.05, stop = 0.6, num = 40}\n[execution]\nblock = 2\n"
)


def tunedimpact(*args, cwd, env=None, umask=None, timeout=120):
    """Run ``python -m tunedimpact ARGS`` and return (exit code, stdout, stderr)."""
    full_env = {**os.environ, **(env or {})}
    proc = subprocess.run(
        [sys.executable, "-m", "tunedimpact", *map(str, args)], cwd=cwd, env=full_env,
        capture_output=True, text=True, timeout=timeout,
        preexec_fn=(lambda: os.umask(umask)) if umask is not None else None,
    )
    return proc.returncode, proc.stdout, proc.stderr


def one_error_line(err: str, *words: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and "Traceback" not in err
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def tree(tmp_path):
    """A working folder with the user's keep.txt and a study spec."""
    (tmp_path / "keep.txt").write_text("the user's file\n")
    (tmp_path / "spec.toml").write_text(SMALL_SPEC)
    return tmp_path


# -- study --out / --overwrite --------------------------------------------------------------
def test_overwrite_of_the_current_directory_is_refused(tree):
    code, _, err = tunedimpact("study", "spec.toml", "--out", ".", "--overwrite",
                               "--workers", "1", cwd=tree)
    assert code == 2
    one_error_line(err, "--out", "'.'")
    assert (tree / "keep.txt").read_text() == "the user's file\n"
    assert sorted(p.name for p in tree.iterdir()) == ["keep.txt", "spec.toml"]


def test_overwrite_of_home_is_refused(tree):
    home = tree / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work\n")
    code, _, err = tunedimpact("study", "spec.toml", "--out", "~", "--overwrite",
                               "--workers", "1", cwd=tree, env={"HOME": str(home)})
    assert code == 2
    one_error_line(err, "--out")
    assert (home / "thesis.tex").read_text() == "years of work\n"


def test_root_home_and_cwd_are_never_output_folders(tmp_path, monkeypatch):
    # In-process: the check itself, for the paths a subprocess test must not risk.
    monkeypatch.chdir(tmp_path)
    for path in ("/", ".", "~", str(Path.home()), "..", str(tmp_path)):
        with pytest.raises(OutputError, match="--out"):
            check_store(path, "--out", overwrite=True)
        with pytest.raises(OutputError, match="--out"):
            check_folder(path, "--out", own=True)


def test_overwrite_of_a_plain_folder_with_a_user_file_is_refused(tree):
    precious = tree / "precious.zarr"
    precious.mkdir()
    (precious / "notes.txt").write_text("mine\n")
    code, _, err = tunedimpact("study", "spec.toml", "--out", precious, "--overwrite",
                               "--workers", "1", cwd=tree)
    assert code == 2
    one_error_line(err, "--out", "not a tunedimpact study store")
    assert (precious / "notes.txt").read_text() == "mine\n"
    assert [p.name for p in precious.iterdir()] == ["notes.txt"]


def test_out_at_an_existing_plain_folder_says_so(tree):
    plain = tree / "plain.zarr"
    plain.mkdir()
    (plain / "data.csv").write_text("1,2\n")
    code, _, err = tunedimpact("study", "spec.toml", "--out", plain, "--workers", "1", cwd=tree)
    assert code == 2
    line = one_error_line(err, "--out", "plain.zarr", "not a tunedimpact study store")
    assert "None" not in line
    assert (plain / "data.csv").read_text() == "1,2\n"


def test_store_path_is_checked_before_any_work(tree):
    for out, words in (("keep.txt", ("a file",)), ("missing/r.zarr", ("does not exist",)),
                       ("results.nc", (".zarr",))):
        code, _, err = tunedimpact("study", "spec.toml", "--out", out, "--workers", "1",
                                   cwd=tree)
        assert code == 2
        one_error_line(err, "--out", *words)
    assert (tree / "keep.txt").read_text() == "the user's file\n"
    assert not (tree / "missing").exists() and not (tree / "results.nc").exists()


def test_overwrite_replaces_only_a_marked_store_without_links_out(tree):
    code, _, err = tunedimpact("study", "spec.toml", "--out", "r.zarr", "--workers", "1",
                               cwd=tree)
    assert code == 0, err
    assert store_marker(tree / "r.zarr")["spec_sha256"]
    # a link inside the store to the user's file: --overwrite must not go near it
    (tree / "r.zarr" / "shortcut").symlink_to(tree / "keep.txt")
    code, _, err = tunedimpact("study", "spec.toml", "--out", "r.zarr", "--overwrite",
                               "--workers", "1", cwd=tree)
    assert code == 2
    one_error_line(err, "--out", "link")
    assert (tree / "keep.txt").read_text() == "the user's file\n"
    (tree / "r.zarr" / "shortcut").unlink()
    code, _, err = tunedimpact("study", "spec.toml", "--out", "r.zarr", "--overwrite",
                               "--workers", "1", cwd=tree)
    assert code == 0, err
    assert sorted(p.name for p in tree.iterdir()) == ["keep.txt", "r.zarr", "spec.toml"]


def test_interrupted_overwrite_leaves_the_old_store_intact(tree):
    import xarray as xr

    code, _, err = tunedimpact("study", "spec.toml", "--out", "r.zarr", "--workers", "1",
                               cwd=tree)
    assert code == 0, err
    with xr.open_zarr(tree / "r.zarr") as ds:
        old = ds.load()
    (tree / "slow.toml").write_text(SLOW_SPEC)
    cmd = [sys.executable, "-m", "tunedimpact", "study", "slow.toml", "--out", "r.zarr",
           "--overwrite", "--workers", "1"]
    proc = subprocess.Popen(cmd, cwd=tree, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    done = tree / "r.zarr.tunedimpact-new" / "progress" / "done" / "c"
    deadline = time.time() + 60
    while time.time() < deadline and proc.poll() is None:
        if done.is_dir() and len(list(done.iterdir())) >= 10:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "saved in r.zarr.tunedimpact-new (beside r.zarr, which is untouched)" in err
    with xr.open_zarr(tree / "r.zarr") as ds:
        assert ds.load().identical(old)  # the old result, whole
    # the same command resumes the new store and swaps it in when it is complete
    code, _, err = tunedimpact(*cmd[3:], cwd=tree)
    assert code == 0, err
    assert "resuming r.zarr.tunedimpact-new:" in err and "blocks reused" in err
    with xr.open_zarr(tree / "r.zarr") as ds:
        assert ds.sizes["mass_ratio"] == 10 and bool((ds["status"] == 0).all())
    assert sorted(p.name for p in tree.iterdir()) == ["keep.txt", "r.zarr", "slow.toml",
                                                      "spec.toml"]


# -- single files: simulate / orbits / bifurcation --------------------------------------------
SIM = ("simulate", "--sigma", "0.343", "--impacts", "200")


def test_simulate_checks_out_before_it_runs(tree):
    (tree / "folder.nc").mkdir()
    for out, words in (("missing/run.nc", ("does not exist",)), ("run.txt", (".nc",)),
                       ("folder.nc", ("folder",))):
        code, stdout, err = tunedimpact(*SIM, "--out", out, cwd=tree)
        assert code == 2, err
        one_error_line(err, "--out", *words)
        assert "impacts" not in stdout  # nothing was simulated
    assert not (tree / "missing").exists() and not (tree / "run.txt").exists()
    code, stdout, err = tunedimpact(*SIM, "--plot", "phase", "--png", "plot.jpg", cwd=tree)
    assert code == 2 and "impacts" not in stdout
    one_error_line(err, "--png", ".png")


def test_simulate_into_an_unwritable_folder_fails_before_the_run(tree):
    if os.geteuid() == 0:  # root writes anywhere; /proc refuses new files even to root
        target = Path("/proc") / "run.nc"
    else:
        ro = tree / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        target = ro / "run.nc"
    try:
        code, stdout, err = tunedimpact(*SIM, "--out", target, cwd=tree)
    finally:
        if target.parent != Path("/proc"):
            target.parent.chmod(0o700)
    assert code == 2
    one_error_line(err, "--out", "not writable")
    assert "impacts" not in stdout


def test_a_user_file_is_never_replaced_but_our_own_is(tree):
    user = tree / "result.nc"
    user.write_bytes(b"CDF\x01 not tunedimpact's")
    code, stdout, err = tunedimpact(*SIM, "--out", user, cwd=tree)
    assert code == 2 and "impacts" not in stdout
    one_error_line(err, "--out", "not written by tunedimpact")
    assert user.read_bytes() == b"CDF\x01 not tunedimpact's"
    for plot_opt in (("orbits", "--points", "20", "--plot", "keep.png"),):
        (tree / "keep.png").write_bytes(b"\x89PNG\r\n\x1a\n a user's picture")
        code, _, err = tunedimpact(*plot_opt, cwd=tree)
        assert code == 2
        one_error_line(err, "--plot", "not written by tunedimpact")
        assert (tree / "keep.png").read_bytes().endswith(b"a user's picture")
    # tunedimpact's own output is replaced on a re-run
    for _ in range(2):
        code, _, err = tunedimpact(*SIM, "--out", "mine.nc", "--plot", "phase", "--png",
                                   "mine.pdf", cwd=tree)
        assert code == 0, err
    assert sorted(p.name for p in tree.iterdir()) == ["keep.png", "keep.txt", "mine.nc",
                                                      "mine.pdf", "result.nc", "spec.toml"]


def test_files_get_the_users_umask(tree):
    code, _, err = tunedimpact(*SIM, "--out", "run.nc", "--plot", "phase", "--png", "run.pdf",
                               cwd=tree, umask=0o027)
    assert code == 0, err
    code, _, err = tunedimpact("figure", "2", "--quick", "--out", "figs", cwd=tree,
                               umask=0o027)
    assert code == 0, err
    for f in [tree / "run.nc", tree / "run.pdf", *(tree / "figs").glob("fig2.*")]:
        assert stat.S_IMODE(f.stat().st_mode) == 0o640, f


# -- figure / reproduce folders --------------------------------------------------------------
def test_figure_does_not_replace_a_users_file_of_the_same_name(tree):
    figs = tree / "figs"
    figs.mkdir()
    (figs / "fig2.png").write_bytes(b"\x89PNG\r\n\x1a\n my own fig2")
    code, _, err = tunedimpact("figure", "2", "--quick", "--out", figs, cwd=tree)
    assert code == 2
    one_error_line(err, "--out", "fig2.png")
    assert (figs / "fig2.png").read_bytes().endswith(b"my own fig2")
    assert sorted(p.name for p in figs.iterdir()) == ["fig2.png"]


def test_reproduce_refuses_the_cwd_and_a_folder_of_other_files(tree):
    code, _, err = tunedimpact("reproduce", "--quick", "--out", ".", cwd=tree)
    assert code == 2
    one_error_line(err, "--out")
    papers = tree / "papers"
    papers.mkdir()
    (papers / "draft.md").write_text("draft\n")
    code, _, err = tunedimpact("reproduce", "--quick", "--out", papers, cwd=tree)
    assert code == 2
    one_error_line(err, "--out", MANIFEST)
    assert sorted(p.name for p in papers.iterdir()) == ["draft.md"]
    assert sorted(p.name for p in tree.iterdir()) == ["keep.txt", "papers", "spec.toml"]
