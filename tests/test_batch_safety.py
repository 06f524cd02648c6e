"""The batch loses nothing and leaves nothing behind: outputs that would overwrite each other,
jobs without an input, a job failing after its first output was written, a run killed
outright. Through the command line, as a user runs it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import FIXTURES
from test_batch import BATCH, SUZANNE, progress, run

bpy = pytest.importorskip("bpy")
pytest.importorskip("meshtag")


def files(folder):
    return sorted(p.name for p in folder.iterdir())


def spec_file(tmp_path, jobs):
    path = tmp_path / "jobs.json"
    path.write_text(json.dumps({"jobs": jobs}))
    return path


JOB = {"input": str(SUZANNE), "wounds": [{"face": 7, "level": 1}]}


def test_two_jobs_with_one_output_path_are_refused_before_running(tmp_path):
    spec = spec_file(tmp_path, [{**JOB, "name": "a", "output": "o.blend"},
                                {**JOB, "name": "b", "output": "o.blend"}])  # fmt: skip
    proc = run("--spec", spec)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "job 1 ('a') \"output\" and job 2 ('b') \"output\" both write" in proc.stderr
    assert progress(proc.stdout) == [] and files(tmp_path) == ["jobs.json"]


def test_render_and_mask_on_one_path_are_refused(tmp_path):
    png = tmp_path / "x.png"
    proc = run("--input", SUZANNE, "--face", 7, "--render", png, "--mask", png)
    assert proc.returncode == 2 and "--render and --mask: both write" in proc.stderr


def test_a_job_without_input_is_refused_not_run_on_the_default_cube(tmp_path):
    spec = spec_file(tmp_path, [{"name": "none", "wounds": [{"face": 1}], "meta": "m.json"},
                                {**JOB, "name": "good", "meta": "g.json"}])  # fmt: skip
    proc = run("--spec", spec)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert [(name, status) for _, _, name, status, _ in progress(proc.stdout)] == [
        ("none", "FAILED"), ("good", "ok")]  # fmt: skip
    assert 'no "input"' in proc.stdout
    assert files(tmp_path) == ["g.json", "jobs.json"]
    assert json.loads((tmp_path / "g.json").read_text())["input"] == str(SUZANNE)
    spec = spec_file(tmp_path, [{**JOB, "input": None, "meta": "n.json"}])
    proc = run("--spec", spec)
    assert proc.returncode == 2 and "input: expected a file path, got null" in proc.stderr


def test_a_meta_path_that_is_a_folder_fails_the_job_and_writes_no_blend(tmp_path):
    (tmp_path / "meta.json").mkdir()
    proc = run("--input", SUZANNE, "--face", 7, "--level", 1, "--output", tmp_path / "o.blend",
               "--meta", tmp_path / "meta.json")  # fmt: skip
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "meta.json: it is a folder" in proc.stdout
    assert files(tmp_path) == ["meta.json"], "no .blend, no temporaries"


def test_a_negative_face_on_the_command_line_exits_2(tmp_path):
    proc = run("--input", SUZANNE, "--face", -1, "--output", tmp_path / "o.blend")
    assert proc.returncode == 2 and "a face index is >= 0, got -1" in proc.stderr


def test_a_rerun_after_kill_9_removes_the_killed_runs_temporaries(tmp_path):
    jobs = [{**JOB, "name": f"j{i}", "output": f"j{i}.blend", "render": f"j{i}.png",
             "resolution": 24, "samples": 1} for i in range(3)]  # fmt: skip
    spec = spec_file(tmp_path, jobs)
    proc = subprocess.Popen([sys.executable, str(BATCH), "--spec", str(spec)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 120
    hidden = []
    while time.monotonic() < deadline and proc.poll() is None:
        # the .blend is staged first, then the job renders: kill it while the temporary exists
        hidden = [n for n in os.listdir(tmp_path) if n.startswith(".j") and n.endswith(".blend")]
        if hidden:
            os.kill(proc.pid, signal.SIGKILL)
            break
        time.sleep(0.02)
    proc.wait(timeout=60)
    assert hidden, "the run ended before a temporary could be seen"
    assert proc.returncode == -signal.SIGKILL
    assert any(n.startswith(".") for n in os.listdir(tmp_path)), "kill -9 leaves temporaries"
    again = run("--spec", spec)
    assert again.returncode == 0, again.stdout + again.stderr
    assert files(tmp_path) == sorted(
        ["jobs.json"] + [f"j{i}.{ext}" for i in range(3) for ext in ("blend", "png")]
    )


def test_a_temporary_of_a_running_batch_is_left_alone(tmp_path):
    """Only temporaries of processes that are gone are removed: a run beside a live one does
    not delete its files."""
    live = tmp_path / f".o.blend.batch-{os.getppid()}-abcd1234.blend"
    dead = tmp_path / ".o.blend.batch-999999999-abcd1234.blend"
    mine = tmp_path / ".o-backup.blend"  # the user's file: not a batch temporary
    for p in (live, dead, mine):
        p.write_text("x")
    proc = run("--input", FIXTURES / "grid.blend", "--face", 7, "--level", 1,
               "--output", tmp_path / "o.blend")  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert live.exists() and mine.exists() and not dead.exists()


def test_bare_output_names_are_written_in_the_working_folder(tmp_path):
    """``--render r.png`` (no folder) from the command line, and a spec given by a bare name
    whose jobs name bare outputs: written in the working folder, nothing else left there."""
    proc = run("--input", SUZANNE, "--face", 7, "--level", 1, "--output", "o.blend",
               "--render", "r.png", "--mask", "m.png", "--meta", "m.json", "--resolution", 16,
               "--samples", 1, cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert files(tmp_path) == ["m.json", "m.png", "o.blend", "r.png"]
    spec_file(tmp_path, [{**JOB, "output": "s.blend", "render": "s.png", "resolution": 16,
                          "samples": 1}])  # fmt: skip
    proc = run("--spec", "jobs.json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert files(tmp_path) == ["jobs.json", "m.json", "m.png", "o.blend", "r.png", "s.blend",
                               "s.png"]  # fmt: skip
