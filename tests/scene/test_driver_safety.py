"""Driver side: the driver deletes only what it wrote, a result is
complete and from this run or absent, a sweep point is its full state point,
a killed sweep leaves nothing running and resumes without redoing finished
points, and every bad input is a clear error (exit 2), never a traceback."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pydriver import post, runner, sweep
from pydriver.rundir import MARKER, RunDirError, scene_hash
from builders import REPO, TINY, alive, assert_input_error, cli, finished, processes_under, scene_file, tiny, wait_for, wait_gone



# --- rule 1: the driver deletes only what it wrote ------------------------------------

def test_run_refuses_a_directory_with_user_files(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("a week of work")
    with pytest.raises(RunDirError, match="files the driver did not write"):
        runner.run(tiny(), out, progress=False)
    p = cli("run", TINY, "-o", out, "--no-progress")
    assert_input_error(p, "files the driver did not write")
    assert sorted(x.name for x in out.iterdir()) == ["thesis.tex"]
    assert (out / "thesis.tex").read_text() == "a week of work"
    assert not list(tmp_path.glob(".mine.*staging*"))


def test_run_refuses_a_file_as_target(tmp_path):
    f = tmp_path / "notes"
    f.write_text("x")
    with pytest.raises(RunDirError, match="not a directory"):
        runner.run(tiny(), f, progress=False)
    assert f.read_text() == "x"


@pytest.mark.parametrize("name", ["", "my run", "a/b", "..", "../escape", "result", "Steps",
                                  "x" * 65])
def test_bad_names_are_refused_at_check(tmp_path, name):
    f = scene_file(tmp_path, [('name = "tiny"', f"name = {json.dumps(name)}")])
    assert_input_error(cli("check", f), "scene.name")


def test_write_never_overwrites_a_users_file(tmp_path):
    (tmp_path / "tiny.in").write_text("# my own hand-written input\n")
    p = cli("write", TINY, "-o", tmp_path)
    assert_input_error(p, "tiny.in", "was not written by the driver")
    assert (tmp_path / "tiny.in").read_text() == "# my own hand-written input\n"
    (tmp_path / "tiny.in").unlink()
    assert cli("write", TINY, "-o", tmp_path).returncode == 0
    assert cli("write", TINY, "-o", tmp_path).returncode == 0       # ours: rewritten


def test_empty_directory_is_taken_over(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    res = runner.run(tiny(), out, progress=False)
    assert res["converged"] and (out / MARKER).exists() and (out / "result.json").exists()


# --- rule 2: a result is complete and from this run, or absent ----------------------------

def test_rerun_replaces_the_old_run_completely(tmp_path):
    out = tmp_path / "run"
    r4 = runner.run(tiny(**{"loading.steps": 4}), out, progress=False)
    assert sorted(p.name for p in (out / "dumps").glob("tiny.[0-9]*.dump"))[-1] == "tiny.0004.dump"
    (out / "dumps" / "stray.txt").write_text("left by hand")      # inside our directory
    r2 = runner.run(tiny(), out, progress=False, analyse=post.summarise)
    dumps = sorted(p.name for p in (out / "dumps").iterdir())
    assert dumps == ["tiny.0000.dump", "tiny.0001.dump", "tiny.0002.dump", "tiny.bonds.dump",
                     "tiny.broken.0001.dump", "tiny.broken.0002.dump"]    # none of the old
    res = json.loads((out / "result.json").read_text())
    assert res["scene_hash"] == r2["scene_hash"] != r4["scene_hash"]
    assert res["load_steps"] == 2
    assert (out / "metrics.csv").read_text().count("\n") == 1 + 2
    assert not list(tmp_path.glob(".run.*"))                      # no staging left


def test_killed_rerun_leaves_the_old_result_in_place(tmp_path):
    out = tmp_path / "run"
    old = runner.run(tiny(), out, progress=False)
    before = {p.relative_to(out): p.stat().st_mtime_ns for p in out.rglob("*")}
    f = scene_file(tmp_path, [("steps = 10", "steps = 400"), ('suction_end = "30 kPa"',
                                                             'suction_end = "400 kPa"')])
    proc = subprocess.Popen([sys.executable, "-m", "pydriver", "run", str(f), "-o", str(out),
                             "--no-progress"], cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not list(tmp_path.glob(".run.staging-*/dumps/*.0004.dump")):
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert list(tmp_path.glob(".run.staging-*")), "the new run should have been under way"
    after = {p.relative_to(out): p.stat().st_mtime_ns for p in out.rglob("*")}
    assert after == before                                        # untouched, still complete
    assert json.loads((out / "result.json").read_text())["scene_hash"] == old["scene_hash"]
    wait_gone(lambda: processes_under(tmp_path))
    runner.run(tiny(), out, progress=False)                       # cleans the leftover staging
    assert not list(tmp_path.glob(".run.staging-*"))


def test_a_second_writer_is_refused(tmp_path):
    out = tmp_path / "run"
    f = scene_file(tmp_path, [("steps = 10", "steps = 300"), ('suction_end = "30 kPa"',
                                                             'suction_end = "300 kPa"')])
    proc = subprocess.Popen([sys.executable, "-m", "pydriver", "run", str(f), "-o", str(out),
                             "--no-progress"], cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not (tmp_path / ".run.lock").exists():
            time.sleep(0.05)
        p = cli("run", TINY, "-o", out, "--no-progress")
        assert_input_error(p, "being written by another process")
    finally:
        proc.kill()
        proc.wait()


# --- rule 3: a sweep point is its full state point ----------------------------------------

def test_equal_points_run_once_and_rows_match_their_parameters(tmp_path):
    out = tmp_path / "sw"
    base = tiny()
    rows = sweep.run_sweep(base, {"material.horizon": [0.003, "3 mm", 0.0031]}, out, jobs=2,
                           progress=False)
    assert len(rows) == 2                                          # 0.003 == "3 mm"
    for r in rows:
        d = out / r["run"]
        rec = json.loads(next(f for f in d.glob("tiny.json")).read_text())
        assert rec["scene"]["material"]["horizon"] == pytest.approx(float(
            str(r["material.horizon"]).replace(" mm", "e-3")))
        assert r["run"] == scene_hash(rec["scene"]) == r["scene_hash"]
    assert len(list(out.glob("*/result.json"))) == 2


def test_changed_base_scene_is_never_answered_with_old_results(tmp_path):
    out = tmp_path / "sw"
    a = sweep.run_sweep(tiny(), {"fracture.soil.critical_stretch": [1e-4]}, out, progress=False)
    b = sweep.run_sweep(tiny(**{"loading.suction_end": 20e3}),
                        {"fracture.soil.critical_stretch": [1e-4]}, out, progress=False)
    assert a[0]["run"] != b[0]["run"]
    assert b[0]["scene_hash"] == b[0]["run"]
    table = (out / "results.csv").read_text().splitlines()
    assert len(table) == 2 and b[0]["run"] in table[1]


def test_table_ignores_a_result_of_another_point(tmp_path):
    out = tmp_path / "sw"
    pts = {"fracture.soil.critical_stretch": [1e-4, 2e-4]}
    rows = sweep.run_sweep(tiny(), pts, out, jobs=2, progress=False)
    r0, r1 = (out / rows[0]["run"]), (out / rows[1]["run"])
    (r1 / "result.json").write_text((r0 / "result.json").read_text())   # a stale copy
    resolved, _ = sweep.resolve(tiny(), sweep.grid(pts))
    table = sweep.write_table(out, resolved)
    assert [r["run"] for r in table] == [rows[0]["run"]]


# --- rule 4: a killed sweep leaves nothing running ----------------------------------------

def descendants(pid):
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        try:
            for t in os.listdir(f"/proc/{p}/task"):
                kids = Path(f"/proc/{p}/task/{t}/children").read_text().split()
                for k in map(int, kids):
                    if k not in out:
                        out.add(k)
                        todo.append(k)
        except OSError:
            pass
    return out


SWEEP_ARGS = ["-p", "loading.steps=30,31,32", "-p", "fracture.soil.critical_stretch=1e-4,2e-4"]


def start_sweep(tmp_path, out, jobs=2, ranks=1):
    f = scene_file(tmp_path, [('suction_end = "30 kPa"', 'suction_end = "90 kPa"'),
                              ("dump_every = 2", "dump_every = 5"), ("map_steps = [4, 10]", "map_steps = []")])
    proc = subprocess.Popen([sys.executable, "-m", "pydriver", "sweep", str(f), "-o", str(out),
                             "-j", str(jobs), "-n", str(ranks), "--no-progress", *SWEEP_ARGS],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return f, proc


def resume_and_check(f, out, done_before, ranks=1):
    p = cli("sweep", f, "-o", out, "-j", str(2 // ranks), "-n", ranks, "--no-progress",
            *SWEEP_ARGS, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    table = (out / "results.csv").read_text().splitlines()
    runs = [ln.split(",")[0] for ln in table[1:]]
    assert len(runs) == 6 and len(set(runs)) == 6                 # every point once
    for name, mtime in done_before.items():                       # finished: not redone
        assert (out / name / "result.json").stat().st_mtime_ns == mtime
    assert not list(out.glob(".*.staging-*"))


@pytest.mark.slow
@pytest.mark.parametrize("ranks", [1, pytest.param(2, marks=pytest.mark.mpi)])
def test_kill_9_of_the_sweep_leaves_nothing_running_and_resumes(tmp_path, ranks):
    """Two workers running one-rank LAMMPS, or one worker running mpirun -np 2."""
    out = tmp_path / "sw"
    f, proc = start_sweep(tmp_path, out, jobs=2 // ranks, ranks=ranks)
    # a run finished and another one's LAMMPS running: waiting for two at
    # once could miss every instant of a sweep whose workers spend much of
    # their time in post-processing (a clean-clone CI run timed out so)
    wait_for(lambda: len(finished(out)) >= 1 and len(processes_under(out)) >= 1)
    family = descendants(proc.pid)
    assert family
    os.kill(proc.pid, signal.SIGKILL)                             # the main process only
    proc.wait()
    wait_gone(lambda: {p for p in family if alive(p)} | processes_under(out))
    done = finished(out)
    assert 1 <= len(done) < 6
    resume_and_check(f, out, done, ranks)


@pytest.mark.slow
def test_kill_9_of_a_worker_loses_no_point(tmp_path):
    out = tmp_path / "sw"
    f, proc = start_sweep(tmp_path, out)
    wait_for(lambda: len(processes_under(out)) >= 1)
    lmp = next(iter(processes_under(out)))
    worker = int(Path(f"/proc/{lmp}/stat").read_text().rsplit(")", 1)[1].split()[1])
    assert worker != proc.pid
    os.kill(worker, signal.SIGKILL)
    text, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, text
    assert "a worker died" in text
    table = (out / "results.csv").read_text().splitlines()
    assert len(table) == 7 and len({ln.split(",")[0] for ln in table[1:]}) == 6
    assert not processes_under(out) and not alive(worker)
    resume_and_check(f, out, finished(out))                       # nothing left to do


def test_step_bars_end_at_their_totals(tmp_path):
    bars = sweep._StepBars(tmp_path, {"a": 7, "b": 5})
    seen = {}
    for rid in ("a", "b"):
        b = bars._bar(rid)
        orig = b.close
        b.close = (lambda b=b, rid=rid, orig=orig: (seen.__setitem__(rid, (b.n, b.total)), orig()))
    bars.finish("a", 7)
    bars.finish("b", 3)                   # a run that stopped early shows where it stopped
    assert seen == {"a": (7, 7), "b": (3, 5)}


# --- rule 5: every bad input is a clear error ---------------------------------------------

def test_unreadable_scene_paths(tmp_path):
    assert_input_error(cli("check", tmp_path / "nope.toml"), "no such scene file")
    assert_input_error(cli("check", tmp_path), "is a directory")
    (tmp_path / "latin1.toml").write_bytes('[scene]\nname = "b\xe9"\n'.encode("latin-1"))
    assert_input_error(cli("check", tmp_path / "latin1.toml"), "not UTF-8")
    (tmp_path / "blob.toml").write_bytes(b"\x7fELF\x00\x01\x02")
    assert_input_error(cli("check", tmp_path / "blob.toml"), "binary file")


@pytest.mark.parametrize("change,field", [
    (("steps = 10", "steps = 10000000000000"), "loading.steps: must be in 1..1000000"),
    (("steps = 10", "steps = 1e13"), "loading.steps: expected an integer"),
    (('horizon = "3 mm"', 'horizon = "3 mm"\n\n[contact]\nr_sh = "1 m"'), "contact.r_sh"),
    (('horizon = "3 mm"', 'horizon = "3 mm"\nyoungs_modulus = "1 kPa"'),
     "material.youngs_modulus: the free linear shrinkage strain"),
])
def test_bad_values_fail_at_check(tmp_path, change, field):
    f = scene_file(tmp_path, [change])
    assert_input_error(cli("check", f), field)


@pytest.mark.parametrize("args,words", [
    (["sweep", TINY, "-j", "-1", "-p", "loading.steps=2"], ["-j/--jobs", "must be an integer >= 1"]),
    (["run", TINY, "-n", "-3"], ["-n/--nprocs", "must be an integer >= 1"]),
    (["sweep", TINY, "-p", "loading.steps=2", "-p", "loading.steps=3"], ["given twice"]),
    (["sweep", TINY, "-p", "loading.steps"], ["expected FIELD=V1,V2"]),
    (["sweep", TINY, "-p", "loading.nope=2"], ["loading.nope: unknown field"]),
])
def test_bad_command_lines(args, words, tmp_path):
    assert_input_error(cli(*args, "-o", tmp_path / "x") if args[0] == "sweep"
                       else cli(*args, "-o", tmp_path / "x"), *words)


def test_maps_refuses_another_scene_and_defaults_to_its_own(tmp_path):
    out = tmp_path / "run"
    runner.run(tiny(), out, progress=False)
    assert_input_error(cli("maps", out, TINY), "is not the scene")
    p = cli("maps", out)
    assert p.returncode == 0, p.stderr
    assert "final_primary" in p.stdout
    assert_input_error(cli("maps", tmp_path), "not a run directory")


def test_lammps_failure_reaches_the_user_as_its_error_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "LAMMPS_PLUGIN_PATH"}
    env["PERI_UNSAT_PLUGIN_DIR"] = str(tmp_path)                  # a broken plugin there
    (tmp_path / "peri_unsatplugin.so").write_bytes(b"not a shared object")
    p = cli("run", TINY, "-o", tmp_path / "run", "--no-progress", env=env)
    assert p.returncode == 1, p.stderr
    assert "ERROR: Unrecognized pair style 'peri/unsat'" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "run").exists()                        # no result, not even partial


# --- rule 7, driver side: an unconverged run is flagged -------------------------------------

def test_unconverged_run_is_flagged_and_exits_3(tmp_path):
    f = scene_file(tmp_path, [("[output]", "[solver]\nmaxiter = 1\n\n[output]")])
    p = cli("run", f, "-o", tmp_path / "run", "--no-progress")
    assert p.returncode == 3, p.stderr
    assert "NOT CONVERGED" in p.stderr
    res = json.loads((tmp_path / "run" / "result.json").read_text())
    assert res["converged"] is False and res["stopped_at_step"] == 1
    assert res["load_steps"] == 1 and res["load_steps_requested"] == 10
    assert res["bonds_broken"] == 0
    p = cli("run", f, "-o", tmp_path / "run", "--no-progress", "--allow-unconverged")
    assert p.returncode == 0, p.stderr


def test_more_ranks_than_cores_is_refused(tmp_path):
    p = cli("run", TINY, "-o", tmp_path / "run", "-n", (os.cpu_count() or 1) + 1, "--no-progress")
    assert_input_error(p, "exceeds the", "cores of this machine")
    assert not (tmp_path / "run").exists()


def test_missing_plugin_is_a_clear_run_error(tmp_path, monkeypatch):
    """Without the built plugin a run stops before LAMMPS with the file it
    needs and how to build it (exit 1, no traceback)."""
    env = dict(os.environ, PERI_UNSAT_PLUGIN_DIR=str(tmp_path / "nowhere"))
    p = subprocess.run([sys.executable, "-m", "pydriver", "run", str(TINY), "-o",
                        str(tmp_path / "run"), "--no-progress"], env=env, capture_output=True,
                       text=True, cwd=REPO)
    assert p.returncode == 1, p.stderr[-1500:]
    assert "peri_unsatplugin.so does not exist: build the plugin with `make build`" in p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "run").exists()


def test_a_second_sweep_of_the_same_base_keeps_the_first_ones_rows(tmp_path):
    """More values into the same directory: results.csv lists the points of
    both sweeps once each, nothing is rerun; the rows returned are the
    second sweep's."""
    out = tmp_path / "sw"
    a = sweep.run_sweep(tiny(), {"fracture.soil.critical_stretch": [1e-4]}, out, progress=False)
    mtime = (out / a[0]["run"] / "result.json").stat().st_mtime_ns
    b = sweep.run_sweep(tiny(), {"fracture.soil.critical_stretch": [1e-4, 2e-4]}, out,
                        progress=False)
    c = sweep.run_sweep(tiny(), {"material.horizon": [0.0031]}, out, progress=False)
    assert (out / a[0]["run"] / "result.json").stat().st_mtime_ns == mtime     # not rerun
    assert [r["run"] for r in c] != [r["run"] for r in b]
    table = list(csv.DictReader((out / "results.csv").open()))
    runs = [r["run"] for r in table]
    assert sorted(runs) == sorted({r["run"] for r in a + b + c}) and len(runs) == 3
    rec = json.loads((out / "sweep.json").read_text())
    assert sorted(q["run"] for q in rec["points"]) == sorted(runs)
