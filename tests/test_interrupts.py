"""Interrupts: SIGINT (Ctrl-C) and SIGTERM end every command with exit code 130 / 143 and one
line saying what is saved, no traceback; the embedded Dask cluster goes down with the
command; a study and ``reproduce`` resume where they stopped.

Each test sends a real signal to a real ``python -m tunedimpact`` subprocess.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

#: 600 blocks of 2 points: about 10 s on one core, so a signal lands midway.
SPEC = (
    'analysis = "modes"\n[parameters]\nalpha = 0.84\ndelta = 0.67\n'
    "[grid]\nmass_ratio = {start = 0.001, stop = 0.03, num = 30}\n"
    "sigma = {start = 0.05, stop = 0.6, num = 40}\n[execution]\nblock = 2\n"
)
NBLOCKS = 600
SAVED = re.compile(r"^interrupted: (\d+)/(\d+) blocks saved in (\S+); run the same command "
                   r"to resume$")


class Command:
    """``python -m tunedimpact ARGS`` in its own session (so that a signal can be sent to
    its whole process group, as a terminal's Ctrl-C is), with stderr collected live."""

    def __init__(self, *args, cwd: Path, umask: int | None = None):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tunedimpact", *map(str, args)], cwd=cwd,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
            preexec_fn=(lambda: os.umask(umask)) if umask is not None else None,
        )
        self.err: list[str] = []
        self.out: list[str] = []
        self._readers = [threading.Thread(target=self._read, args=(s, b), daemon=True)
                         for s, b in ((self.proc.stderr, self.err), (self.proc.stdout, self.out))]
        for t in self._readers:
            t.start()

    @staticmethod
    def _read(stream, buf):
        for line in stream:
            buf.append(line)

    def wait_until(self, predicate, timeout: float = 90.0) -> None:
        deadline = time.time() + timeout
        while time.time() < deadline:
            if predicate():
                return
            if self.proc.poll() is not None:
                raise AssertionError(f"ended early ({self.proc.returncode}): {self.stderr}")
            time.sleep(0.02)
        raise AssertionError(f"timed out waiting; stderr so far: {self.stderr}")

    def signal(self, sig: int, *, group: bool = False) -> float:
        """Send ``sig``; returns the seconds until the command had exited."""
        t0 = time.time()
        if group:
            os.killpg(self.proc.pid, sig)
        else:
            self.proc.send_signal(sig)
        self.proc.wait(timeout=60)
        for t in self._readers:
            t.join(timeout=10)
        return time.time() - t0

    @property
    def stderr(self) -> str:
        return "".join(self.err)

    def children(self) -> list[int]:
        """Pids of the command's child processes (Linux /proc)."""
        kids = []
        for task in Path(f"/proc/{self.proc.pid}/task").iterdir():
            kids += [int(p) for p in (task / "children").read_text().split()]
        return kids


def the_one_line(cmd: Command, code: int) -> str:
    """The command exited with ``code`` and printed exactly one line, no traceback."""
    err = cmd.stderr
    assert cmd.proc.returncode == code, err
    assert "Traceback" not in err and "never awaited" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    interrupted = [line for line in lines if line.startswith("interrupted:")]
    assert len(interrupted) == 1, err
    assert interrupted[0] == lines[-1], err
    return interrupted[0]


def blocks_done(store: Path) -> int:
    done = store / "progress" / "done" / "c"
    return len(list(done.iterdir())) if done.is_dir() else 0


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def all_gone(pids: list[int], within: float = 5.0) -> bool:
    """Every process of ``pids`` has exited within ``within`` seconds. A worker that is still
    tearing itself down when the command exits (its memory already released) is given the
    time the requirement allows rather than judged at one instant."""
    deadline = time.time() + within
    while any(alive(p) for p in pids):
        if time.time() > deadline:
            return False
        time.sleep(0.02)
    return True


def sigint_held(pid: int, tid: int | None = None) -> bool:
    """SIGINT is blocked or ignored in thread ``tid`` (default: the main thread) of ``pid``."""
    try:
        status = Path(f"/proc/{pid}/task/{tid or pid}/status").read_text()
    except OSError:
        return False
    masks = {k: int(v, 16) for k, v in (line.split(":") for line in status.splitlines()
                                        if line.startswith(("SigBlk:", "SigIgn:")))}
    bit = 1 << (signal.SIGINT - 1)
    return bool((masks["SigBlk"] | masks["SigIgn"]) & bit)


def in_session(sid: int) -> list[int]:
    """Live processes of session ``sid`` (a command started with ``start_new_session`` and
    all it started, also those that outlived it)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z" and int(fields[3]) == sid:
                pids.append(int(entry.name))
    return pids


@pytest.fixture
def spec(tmp_path):
    (tmp_path / "spec.toml").write_text(SPEC)
    return tmp_path


def test_serial_study_sigint_then_sigterm_then_resume(spec):
    store = spec / "s.zarr"
    cmd = Command("study", "spec.toml", "--out", store, "--workers", "1", cwd=spec)
    cmd.wait_until(lambda: blocks_done(store) >= 20)
    cmd.signal(signal.SIGINT)
    m = SAVED.match(the_one_line(cmd, 130))
    assert m, cmd.stderr
    first = int(m.group(1))
    assert 20 <= first < NBLOCKS and int(m.group(2)) == NBLOCKS
    assert blocks_done(store) == first  # the line tells the truth

    again = Command("study", "spec.toml", "--out", store, "--workers", "1", cwd=spec)
    again.wait_until(lambda: blocks_done(store) >= first + 10)
    again.signal(signal.SIGTERM)
    m = SAVED.match(the_one_line(again, 143))
    assert m and int(m.group(1)) == blocks_done(store) > first
    assert f"resuming {store}: {first} blocks reused, {NBLOCKS - first} to compute" in \
        again.stderr


def test_dask_study_sigterm_and_ctrl_c_shut_the_cluster_down(spec):
    store = spec / "d.zarr"
    cmd = Command("study", "spec.toml", "--out", store, "--workers", "2", cwd=spec)
    cmd.wait_until(lambda: blocks_done(store) >= 5)
    workers = cmd.children()
    # a terminal's Ctrl-C must not reach the workers themselves (each would print a traceback)
    spawned = [p for p in workers if "spawn_main" in Path(f"/proc/{p}/cmdline").read_text()]
    assert len(spawned) == 2 and all(sigint_held(p) for p in spawned)
    elapsed = cmd.signal(signal.SIGTERM)
    m = SAVED.match(the_one_line(cmd, 143))
    assert m and int(m.group(1)) == blocks_done(store)
    assert elapsed < 8, f"took {elapsed:.1f} s to exit"  # cluster down in ~2 s, then exit
    assert workers and all_gone(workers)

    # Ctrl-C in a terminal reaches every process of the group, the workers included
    first = blocks_done(store)
    again = Command("study", "spec.toml", "--out", store, "--workers", "2", cwd=spec)
    again.wait_until(lambda: blocks_done(store) >= first + 5)
    workers = again.children()
    elapsed = again.signal(signal.SIGINT, group=True)
    m = SAVED.match(the_one_line(again, 130))
    assert m and int(m.group(1)) == blocks_done(store) > first
    assert f"resuming {store}: {first} blocks reused" in again.stderr
    assert elapsed < 8, f"took {elapsed:.1f} s to exit"
    assert all_gone(workers)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_dask_study_signal_while_the_cluster_starts(spec, sig, code):
    # The embedded cluster starts with SIGINT held in the main thread (so that the workers
    # spawned meanwhile never see a terminal's Ctrl-C); a signal sent then was once lost and
    # the study ran to its end with exit 0.
    store = spec / "w.zarr"
    cmd = Command("study", "spec.toml", "--out", store, cwd=spec)  # default workers
    try:
        # after the plan line (the imports are done), the start-up window is where the
        # main thread holds SIGINT
        cmd.wait_until(lambda: any(line.startswith("study:") for line in cmd.err))
        cmd.wait_until(lambda: sigint_held(cmd.proc.pid), timeout=60)
        elapsed = cmd.signal(sig, group=True)
        assert the_one_line(cmd, code).startswith("interrupted:")
        assert elapsed < 15, f"took {elapsed:.1f} s to exit"
        deadline = time.time() + 10  # killed workers may take a moment to go
        while in_session(cmd.proc.pid) and time.time() < deadline:
            time.sleep(0.1)
        assert in_session(cmd.proc.pid) == [], "processes left behind"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(cmd.proc.pid, signal.SIGKILL)


def test_simulate_sigint_and_sigterm(tmp_path):
    args = ("simulate", "--sigma", "0.343", "--impacts", "2000000", "--out", "run.nc")
    for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        cmd = Command(*args, cwd=tmp_path)
        # the plan line is printed just before the run starts
        cmd.wait_until(lambda c=cmd: any(line.startswith("simulate") for line in c.err))
        time.sleep(1.0)
        cmd.signal(sig)
        assert the_one_line(cmd, code) == "interrupted: nothing saved"
        assert list(tmp_path.iterdir()) == []  # no half-written file


def figures_recorded(out: Path) -> set[str]:
    """The figures the reproduce manifest in ``out`` records as finished."""
    try:
        return set(json.loads((out / ".tunedimpact-manifest.json").read_text())["figures"])
    except (OSError, ValueError, KeyError):
        return set()


def test_reproduce_resumes_per_figure_and_writes_the_report_last(tmp_path):
    out = tmp_path / "rep"
    cmd = Command("reproduce", "--quick", "--out", out, cwd=tmp_path, umask=0o027)
    # figure 5 is finished when the manifest records it (after its last file), not when its
    # first file appears (CI under load once signalled in between: 4 figures saved, not 5)
    cmd.wait_until(lambda: "5" in figures_recorded(out), timeout=120)
    cmd.signal(signal.SIGINT)
    line = the_one_line(cmd, 130)
    m = re.match(r"interrupted: (\d+)/10 figures saved in (\S+) \(([\d, ]+)\), the report is "
                 r"written last; run the same command to resume$", line)
    assert m and m.group(2) == str(out), line
    saved = m.group(3).split(", ")
    assert {"2", "3", "4", "5"} <= set(saved)
    assert not (out / "report.md").exists()

    again = Command("reproduce", "--quick", "--out", out, cwd=tmp_path, umask=0o027)
    again.proc.wait(timeout=300)
    for t in again._readers:
        t.join(timeout=10)
    assert again.proc.returncode == 0, again.stderr
    log = again.stderr
    for n in saved:
        assert f"figure {n}: inputs unchanged, files reused" in log
    for n in set(map(str, range(2, 12))) - set(saved):
        assert f"figure {n}: inputs unchanged" not in log
    assert log.index("statements of the paper") > log.index("figure 11")
    report = (out / "report.md").read_text()
    assert all(f"fig{n}.png" in report for n in range(2, 12))
    assert stat.S_IMODE((out / "report.md").stat().st_mode) == 0o640


def _interrupt_inside_numba(code: int):
    """What a signal handler raising inside a Numba kernel's call back into Python gives: a
    SystemError chained to the interrupt (seen with SIGTERM on ``study --workers 1``)."""
    from tunedimpact.outputs import Interrupted

    def raiser(*_args, **_kwargs):
        try:
            raise Interrupted(code=code)
        except Interrupted as exc:
            raise SystemError("CPUDispatcher(<function scan_flights>) returned a result "
                              "with an exception set") from exc

    return raiser


def test_interrupt_chained_to_a_numba_systemerror_is_the_interrupt(spec, monkeypatch, capsys):
    import importlib

    from tunedimpact.cli import main

    study = importlib.import_module("tunedimpact.studies.study")
    sim = importlib.import_module("tunedimpact.engine.simulate")

    monkeypatch.chdir(spec)
    monkeypatch.setattr(study, "_compute_block", _interrupt_inside_numba(143))
    with pytest.raises(SystemExit) as info:
        main(["study", "spec.toml", "--out", "r.zarr", "--workers", "1"])
    err = capsys.readouterr().err
    assert info.value.code == 143 and "Traceback" not in err and "SystemError" not in err
    assert SAVED.match(err.strip().splitlines()[-1]), err

    # any other command: the interrupt's line, not a crash
    monkeypatch.setattr(sim, "simulate", _interrupt_inside_numba(130))
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--impacts", "100"])
    err = capsys.readouterr().err
    assert info.value.code == 130 and err.strip().splitlines()[-1] == "interrupted: nothing saved"

    # a SystemError that is not an interrupt is still an error
    def broken(*_args, **_kwargs):
        raise SystemError("a real failure")

    monkeypatch.setattr(sim, "simulate", broken)
    with pytest.raises(SystemError):
        main(["simulate", "--impacts", "100"])
