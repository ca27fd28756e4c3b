"""Bad input, broken files and killed processes: one clear line every time.

Every family of issue 26's table: corrupt run folders, output paths, curriculum and sweep
TOML, ``.dpomdp`` mutants, policy archives, world and shape files, ``--worlds random:``
specs, the environments' constructors, resource abuse, concurrency, signals. The file
mutations are generated with hypothesis (truncation, bit flips, token swaps, huge numbers,
Unicode digits, NaN and inf). What is asserted: exit status 2 with one line on stderr and
no traceback (``ShapeformError`` for the library), or success where the input is in fact
valid; and memory under 1 GiB: ``RLIMIT_AS`` of 1 GiB in every subprocess (the CLI with
numba's kernels loaded peaks at about 0.5 GiB of address space), and for the in-process
cases the test process's peak RSS (``ru_maxrss``), checked at the end of the module.

The default run keeps each property to a few examples; ``make fuzz`` runs the same
properties at ``SHAPEFORM_FUZZ_EXAMPLES`` examples each (marker ``fuzz``: the subprocess
cases that cost seconds each).
"""

from __future__ import annotations

import io
import math
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shapeform.cli import main
from shapeform.decpomdp.dpomdp_reader import parse_dpomdp
from shapeform.env import ShapeFormationEnv
from shapeform.errors import ShapeformError
from shapeform.learn import rundir
from shapeform.learn.curriculum import load_curriculum
from shapeform.learn.sweep import load_sweep
from shapeform.policy import load_policy
from shapeform.vector import VectorEnv
from shapeform.world import parse_shape, parse_world
from shapeform.worldset import load_world_set

PYTHON = sys.executable
SRC = str(Path(__file__).resolve().parents[1] / "src")
GIB = 2**30
EXAMPLES = int(os.environ.get("SHAPEFORM_FUZZ_EXAMPLES", "12"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 12,
                suppress_health_check=list(HealthCheck))
CASES = {"count": 0}
"""Cases run by this module (``make fuzz`` prints the figure)."""


# --- how a refusal must look ------------------------------------------------------------

def shown_lines(err: str) -> list[str]:
    """stderr as a terminal shows it: a progress bar's ``\\r`` redraws overwrite the line."""
    return [line.rsplit("\r", 1)[-1] for line in err.split("\n") if line.rsplit("\r", 1)[-1]]


def assert_one_line(code: int, err: str, expected: tuple[int, ...] = (2,)) -> None:
    CASES["count"] += 1
    lines = shown_lines(err)
    assert "Traceback" not in err, err
    assert code in expected, (code, err)
    if code == 2:
        assert len(lines) == 1, lines
        assert lines[0].startswith(("shapeform: error:", "shapeform ")), lines


def cli(capsys, argv: list[str], expected: tuple[int, ...] = (2,)) -> str:
    """Run the CLI in this process; assert the outcome; return stderr."""
    capsys.readouterr()
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert_one_line(code, err, expected)
    return err


LIMITED = [PYTHON, "-c", ("import resource, runpy; resource.setrlimit(resource.RLIMIT_AS, "
                         f"({GIB}, {GIB})); runpy.run_module('shapeform', "
                         "run_name='__main__', alter_sys=True)")]
"""``python -m shapeform`` with 1 GiB of address space (``RLIMIT_AS``, set in the child
before it imports anything)."""


def cpu_seconds(pid: int) -> float:
    """User and system CPU seconds process ``pid`` has used."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cli_process(argv: list[str], timeout: float = 120.0, interrupt_after: float | None = None,
                expected: tuple[int, ...] = (2,)) -> subprocess.CompletedProcess:
    """``python -m shapeform`` with 1 GiB of address space; SIGINT once it has used
    ``interrupt_after`` CPU seconds, if given (so, however loaded the machine, that long
    after its imports, which take a few)."""
    env = {**os.environ, "PYTHONPATH": SRC}
    with subprocess.Popen([*LIMITED, *map(str, argv)], env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True) as proc:
        if interrupt_after is not None:
            deadline = time.time() + timeout
            while proc.poll() is None and time.time() < deadline \
                    and cpu_seconds(proc.pid) < interrupt_after:
                time.sleep(0.2)
            proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
    CASES["count"] += 1
    assert "Traceback" not in err and "MemoryError" not in err, err
    assert proc.returncode in expected, (proc.returncode, err)
    if proc.returncode in (2, 130):
        assert len(shown_lines(err)) == 1, err
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


# --- a run folder to break --------------------------------------------------------------

@pytest.fixture(scope="module")
def good_run(tmp_path_factory) -> Path:
    """A finished two-iteration line2 run."""
    out = tmp_path_factory.mktemp("good") / "run"
    assert main(["train", "--shape", "line2", "--world", "5x5", "--iterations", "2",
                 "--eval-episodes", "20", "--final-eval-episodes", "20", "--quiet",
                 "--t-min", "20000", "--out", str(out)]) == 0
    return out


def copy_run(good: Path, tmp: Path) -> Path:
    target = tmp / f"run{CASES['count']}-{time.monotonic_ns()}"
    shutil.copytree(good, target, ignore=shutil.ignore_patterns(rundir.LOCK))
    return target


mutations = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0, 1)),
    st.tuples(st.just("flip"), st.floats(0, 1), st.integers(0, 7)),
    st.tuples(st.just("garble"), st.floats(0, 1), st.binary(min_size=1, max_size=16)),
)


def mutate(data: bytes, how: tuple) -> bytes:
    """``data`` truncated, with one bit flipped, or with bytes written over."""
    at = int(how[1] * len(data))
    if how[0] == "truncate":
        return data[:at]
    if how[0] == "flip":
        at = min(at, len(data) - 1)
        return data[:at] + bytes([data[at] ^ (1 << how[2])]) + data[at + 1:]
    return data[:at] + how[2] + data[at + len(how[2]):]


# --- 1. corrupt run folders -------------------------------------------------------------

@FUZZ
@given(name=st.sampled_from([rundir.CHECKPOINT, rundir.CONFIG, rundir.HISTORY,
                             rundir.POLICY, rundir.SUMMARY]),
       how=mutations, command=st.sampled_from(["resume", "plot", "eval"]))
def test_a_damaged_run_folder_is_refused_or_handled(good_run, tmp_path_factory, capsys,
                                                     name, how, command):
    folder = copy_run(good_run, tmp_path_factory.mktemp("mut"))
    path = folder / name
    path.write_bytes(mutate(path.read_bytes(), how))
    argv = {"resume": ["train", "--out", folder, "--resume", "--quiet"],
            "plot": ["plot", folder, "--out", folder / "curve.png"],
            "eval": ["eval", "--policy", folder / rundir.POLICY, "--episodes", "3"]}[command]
    cli(capsys, argv, expected=(0, 2))


def test_a_damaged_checkpoint_falls_back_to_the_previous_one(good_run, tmp_path, capsys):
    folder = copy_run(good_run, tmp_path)
    assert (folder / rundir.PREVIOUS_CHECKPOINT).is_file()
    (folder / rundir.SUMMARY).unlink()
    (folder / rundir.CHECKPOINT).write_bytes(b"PK\x03\x04 damaged")
    err = cli(capsys, ["train", "--out", folder, "--resume", "--quiet"], expected=(0,))
    assert "checkpoint.npz is damaged" in err and "the last good iteration is 1" in err
    (folder / rundir.CHECKPOINT).write_bytes(b"")
    (folder / rundir.PREVIOUS_CHECKPOINT).write_bytes(b"")
    err = cli(capsys, ["train", "--out", folder, "--resume", "--quiet"])
    assert "checkpoint.npz is damaged" in err and "the last good iteration is" in err


@pytest.mark.parametrize("edit", ["no-key", "inf", "string", "negative", "array"])
def test_checkpoint_fields_are_checked(good_run, tmp_path, capsys, edit):
    folder = copy_run(good_run, tmp_path)
    with np.load(folder / rundir.CHECKPOINT) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.pop("run_iteration") if edit == "no-key" else arrays.update(run_iteration={
        "inf": np.array(np.inf), "string": np.array("2"), "negative": np.array(-1),
        "array": np.arange(3)}[edit])
    np.savez(folder / rundir.CHECKPOINT, **arrays)
    (folder / rundir.PREVIOUS_CHECKPOINT).unlink()
    assert "run_iteration" in cli(capsys, ["train", "--out", folder, "--resume"])


def test_the_cpu_seconds_of_a_checkpoint_are_checked_and_optional(good_run, tmp_path,
                                                                  capsys):
    """``run_cpu``: negative, refused in one line; absent (a checkpoint written before it
    was recorded), the resumed run says nan (unknown) rather than a count from zero."""
    folder = copy_run(good_run, tmp_path)
    with np.load(folder / rundir.CHECKPOINT) as data:
        arrays = {k: data[k] for k in data.files}
    assert float(arrays["run_cpu"]) > 0
    np.savez(folder / rundir.CHECKPOINT, **{**arrays, "run_cpu": np.array(-1.0)})
    (folder / rundir.PREVIOUS_CHECKPOINT).unlink()
    (folder / rundir.SUMMARY).unlink()
    assert "run_cpu" in cli(capsys, ["train", "--out", folder, "--resume", "--quiet"])
    arrays.pop("run_cpu")
    np.savez(folder / rundir.CHECKPOINT, **arrays)
    cli(capsys, ["train", "--out", folder, "--resume", "--quiet"], expected=(0,))
    assert math.isnan(rundir.read_summary(folder)["cpu_seconds"])


@pytest.mark.parametrize("keep", [0, 1, 1.5])
def test_resume_refuses_a_truncated_history(good_run, tmp_path, capsys, keep):
    folder = copy_run(good_run, tmp_path)
    text = (folder / rundir.HISTORY).read_text()
    lines = text.splitlines()
    cut = len("\n".join(lines[:1 + int(keep)])) + (len(lines[-1]) // 2 if keep % 1 else 0)
    (folder / rundir.HISTORY).write_text(text[:cut] + "\n")
    (folder / rundir.SUMMARY).unlink()
    assert "history" in cli(capsys, ["train", "--out", folder, "--resume", "--quiet"])


# --- 2. output paths --------------------------------------------------------------------

BAD_OUTS = ["", "/proc/shapeform/x.png", "/sys/x.png", "{file}/x.png", "a" * 300 + ".png",
            "{tmp}/" + "b" * 250]


@pytest.mark.parametrize("out", BAD_OUTS)
@pytest.mark.parametrize("command", [
    ["train", "--shape", "line2", "--iterations", "1"], ["show", "--shape", "line2",
                                                         "--world", "3x3"],
    ["plot", "{run}"], ["exact", "--shape", "line2", "--world", "3x3", "--optimize"],
    ["sweep", "{sweep}"], ["train", "--curriculum", "{curriculum}"],
    ["reproduce", "--budget", "smoke"], ["study", "consistency"],
    ["study", "modelbased"], ["dpomdp", "export", "--shape", "line2", "--world", "3x3"]])
def test_a_bad_out_is_refused_before_any_work(good_run, tmp_path, capsys, command, out):
    (tmp_path / "file").write_text("x")
    (tmp_path / "s.toml").write_text("[grid]\nshape = ['line2']\n[config]\niterations = 1\n")
    (tmp_path / "c.toml").write_text("[config]\nshape = 'line2'\n[[stage]]\nworld = '5x5'\n"
                                     "iterations = 1\n")
    names = {"run": good_run, "sweep": tmp_path / "s.toml", "curriculum": tmp_path / "c.toml",
             "file": tmp_path / "file", "tmp": tmp_path}
    argv = [part.format(**names) for part in command + ["--out", out]]
    began = time.perf_counter()
    cli(capsys, argv)
    assert time.perf_counter() - began < 5


@pytest.mark.parametrize("out", ["curve.xyz", "curve"])
def test_plot_refuses_a_format_it_does_not_have(good_run, tmp_path, capsys, out):
    assert "format" in cli(capsys, ["plot", good_run, "--out", tmp_path / out])


# --- 3. curriculum and sweep TOML -------------------------------------------------------

def toml_values() -> st.SearchStrategy[str]:
    """TOML values a user might write for a number, or an adversary."""
    return st.one_of(
        st.sampled_from(["nan", "inf", "-inf", "true", "1.5", "-3", "1e308", "'²'", "'٣'",
                         "[]", "{}", "[1, 2]", "9" * 30, "9" * 5000, "0", "1", "''",
                         "'line2'", "{a = 1}"]),
        st.integers(-2**70, 2**70).map(str), st.floats(allow_nan=False).map(
            lambda f: {float("inf"): "inf", float("-inf"): "-inf"}.get(f, repr(f))))


FIELDS = ["iterations", "seed", "time_limit", "eval_episodes", "final_eval_episodes", "beta",
          "chains", "workers", "shape", "world", "worlds", "method", "near_goal", "t_min"]


@FUZZ
@given(field=st.sampled_from(FIELDS), value=toml_values(),
       table=st.sampled_from(["config", "grid", "stage", "top"]))
def test_settings_files_are_checked(tmp_path_factory, field, value, table):
    folder = tmp_path_factory.mktemp("toml")
    head = {"config": "[config]\n", "grid": "[grid]\n", "stage": "[[stage]]\nworld='5x5'\n",
            "top": ""}[table]
    text = f"{head}{field} = {value}\n"
    for kind, load, extra in (("sweep", load_sweep, "[config]\nshape='line2'\n"),
                              ("curriculum", load_curriculum,
                               "[[stage]]\nworld='5x5'\n[config]\nshape='line2'\n")):
        path = folder / f"{kind}.toml"
        path.write_text(text + ("" if table == "config" else extra), encoding="utf-8")
        CASES["count"] += 1
        try:
            load(path)
        except ShapeformError as exc:
            assert "\n" not in str(exc)


@FUZZ
@given(how=mutations)
def test_settings_file_mutants(tmp_path_factory, how):
    folder = tmp_path_factory.mktemp("toml")
    text = (b"[grid]\nshape = ['line2', 'square4']\nseed = [0, 1]\n[config]\niterations = 10\n"
            b"beta = 0.9\n")
    path = folder / "s.toml"
    path.write_bytes(mutate(text, how))
    CASES["count"] += 1
    try:
        load_sweep(path)
    except ShapeformError as exc:
        assert "\n" not in str(exc)


@pytest.mark.parametrize("text", [b"\x00\xff\x80binary", b"[config] = 1\n",
                                  b"config = 1\n", b"grid = 'x'\n",
                                  "[grid]\n" + "".join(f"f{k} = [1, 2]\n" for k in range(30)),
                                  "[grid]\nseed = [" + ",".join(map(str, range(400))) + "]\n"
                                  "beta = [" + ",".join(["0.5"] * 400) + "]\n"])
def test_sweep_files_that_are_not_sweeps(tmp_path, capsys, text):
    path = tmp_path / "s.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    cli(capsys, ["sweep", path, "--out", tmp_path / "o", "--dry-run"])


# --- 4. .dpomdp mutants -----------------------------------------------------------------

DPOMDP = sorted((SHARED / "decpomdp").glob("*.dpomdp"))
TOKENS = ["²", "٣", "9" * 30, "-1", "nan", "inf", "1e309", "*", ":", "100000000", "41",
          "64", "y99999999999999999999", "uniform", "identity", ""]


@pytest.mark.skipif(not DPOMDP, reason=f"the shared benchmark files are not at {SHARED}")
@FUZZ
@given(index=st.integers(0, max(len(DPOMDP) - 1, 0)), at=st.floats(0, 1),
       token=st.sampled_from(TOKENS), how=st.sampled_from(["swap", "insert", "truncate"]))
def test_dpomdp_mutants_parse_or_are_refused(index, at, token, how):
    text = DPOMDP[index].read_text(encoding="utf-8")
    words = re.split(r"(\s+)", text)
    k = int(at * (len(words) - 1))
    if how == "swap":
        words[k] = token if words[k].strip() else words[k]
    elif how == "insert":
        words.insert(k, token + " ")
    else:
        words = words[:k]
    CASES["count"] += 1
    try:
        parse_dpomdp("".join(words), "mutant.dpomdp")
    except ShapeformError as exc:
        assert "\n" not in str(exc)


@pytest.mark.parametrize("header", [
    "agents: 2\nstates: 100000000\n", "agents: ²\nstates: 2\n", "agents: 41\nstates: 2\n",
    "agents: 64\nstates: 2\n", "agents: 2\nstates: 3000\n"])
def test_dpomdp_headers_that_would_not_fit(tmp_path, capsys, header):
    n = int(header.split()[1]) if header.split()[1].isascii() else 2
    body = ("discount: 1\nvalues: reward\nstart: uniform\nactions:\n" + "2\n" * n
            + "observations:\n" + "1\n" * n + "T: * : * : * : 0.5\n")
    (tmp_path / "m.dpomdp").write_text(header + body, encoding="utf-8")
    cli(capsys, ["dpomdp", "solve", tmp_path / "m.dpomdp", "--solver", "brute",
                 "--horizon", "1"])


# --- 5. policy archives -----------------------------------------------------------------

def policy_fields(good: Path) -> dict[str, np.ndarray]:
    with np.load(good / rundir.POLICY) as data:
        return {k: data[k] for k in data.files}


odd_arrays = st.one_of(
    st.sampled_from([np.array("x"), np.array(np.nan), np.array(np.inf), np.array(10**12),
                     np.array(-1), np.array(5.0), np.array(True), np.zeros((2, 3)),
                     np.array(["a", "b"]), np.zeros((10**6 + 1, 0)), np.array(2**62)]),
    st.integers(-2**63, 2**63 - 1).map(np.array), st.floats().map(np.array),
    st.text(max_size=5).map(np.array))


@FUZZ
@given(key=st.sampled_from(["format", "version", "theta", "agents", "shared", "kind",
                            "epsilon", "symmetric", "shape_ascii", "world_ascii"]),
       value=odd_arrays, drop=st.booleans())
def test_policy_fields_are_checked(good_run, tmp_path_factory, key, value, drop):
    fields = policy_fields(good_run)
    fields.pop(key) if drop else fields.update({key: value})
    path = tmp_path_factory.mktemp("pol") / "p.npz"
    np.savez(path, **fields)
    CASES["count"] += 1
    try:
        policy = load_policy(path)
    except ShapeformError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
        return
    assert np.all(np.isfinite(policy.theta)) and 0 <= policy.epsilon <= 1


@FUZZ
@given(how=mutations)
def test_policy_file_mutants(good_run, tmp_path_factory, how):
    path = tmp_path_factory.mktemp("pol") / "p.npz"
    path.write_bytes(mutate((good_run / rundir.POLICY).read_bytes(), how))
    CASES["count"] += 1
    try:
        load_policy(path)
    except ShapeformError as exc:
        assert "\n" not in str(exc)


def test_a_plain_npy_or_a_huge_agent_count_is_refused(good_run, tmp_path, capsys):
    np.save(tmp_path / "p.npy", np.zeros(3))
    cli(capsys, ["eval", "--policy", tmp_path / "p.npy"])
    fields = policy_fields(good_run)
    fields.update(agents=np.array(10**12), shared=np.array(True), theta=fields["theta"][:1])
    np.savez(tmp_path / "huge.npz", **fields)
    assert "agents" in cli(capsys, ["eval", "--policy", tmp_path / "huge.npz"])
    buffer = io.BytesIO()  # a zip whose member claims a size it does not have
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("theta.npy", b"\x93NUMPY garbage")
    (tmp_path / "bad.npz").write_bytes(buffer.getvalue())
    cli(capsys, ["eval", "--policy", tmp_path / "bad.npz"])


# --- 6. world and shape files, world sets -----------------------------------------------

art = st.text(alphabet=st.sampled_from(list(".#o \n;x²٣\t\r") + ["\x00", "é"]), max_size=200)


@FUZZ
@given(text=art)
def test_world_and_shape_art_parses_or_is_refused(text):
    CASES["count"] += 2
    for parse in (parse_world, parse_shape):
        try:
            parse(text, "art")
        except ShapeformError as exc:
            assert "\n" not in str(exc)


@pytest.mark.parametrize("spec", ["5000x5000", "1001x1000", "1000x1001", "0x5", "²x5",
                                  "٣x٣", "9" * 40 + "x5", "{big}", "{binary}"])
def test_worlds_too_big_or_not_worlds(tmp_path, capsys, spec):
    (tmp_path / "big.txt").write_text(("." * 1001 + "\n") * 1000)
    (tmp_path / "binary.txt").write_bytes(b"\xff\xfe..\n")
    spec = spec.format(big=tmp_path / "big.txt", binary=tmp_path / "binary.txt")
    cli(capsys, ["eval", "--shape", "line2", "--world", spec, "--episodes", "1"])


@pytest.mark.fuzz
def test_a_5000_square_world_file_is_refused_in_bounded_memory(tmp_path):
    (tmp_path / "w.txt").write_text(("." * 5000 + "\n") * 5000)
    cli_process(["eval", "--shape", "line2", "--world", tmp_path / "w.txt"])


spec_items = st.one_of(
    st.tuples(st.sampled_from(["size", "count", "seed", "blocks", "block", "walls", "gaps",
                               "other"]),
              st.one_of(st.integers(-5, 10**25).map(str), st.sampled_from(
                  ["0", "1-0", "5-", "-", "²", "٣", "nan", "1e9", "", "3-3-3"]))))


@FUZZ
@given(items=st.lists(spec_items, max_size=4))
def test_random_world_specs_are_checked(items):
    spec = "random:" + ",".join(f"{k}={v}" for k, v in items)
    CASES["count"] += 1
    try:
        worlds = load_world_set(spec, parse_shape("oo"))
    except ShapeformError as exc:
        assert "\n" not in str(exc)
        return
    assert worlds


@pytest.mark.parametrize("spec", ["random:block=0", "random:seed=" + "9" * 25,
                                  "random:blocks=1000000000", "random:count=10000000",
                                  "random:" + ",".join(["size=5"] * 8000),
                                  ",".join(["5x5"] * 20000), "x" * 80000])
def test_world_set_specs_that_are_too_much(capsys, spec):
    cli(capsys, ["eval", "--shape", "line2", "--world", "5x5", "--worlds", spec,
                 "--episodes", "1"])


# --- 7. the environments' constructors --------------------------------------------------

weird = st.one_of(st.none(), st.booleans(), st.integers(-10, 10**5), st.floats(),
                  st.text(max_size=8), st.sampled_from([[], {}, (1,), b"5x5", 1.5, "5x5",
                                                        "line2", "square4", 10**9]))


@FUZZ
@given(kwargs=st.dictionaries(st.sampled_from(["shape", "world", "max_cycles", "symmetric",
                                               "observation", "num_envs", "seed"]),
                              weird, max_size=3), vector=st.booleans())
def test_env_constructors_check_their_arguments(kwargs, vector):
    if not vector:
        kwargs.pop("num_envs", None)
        kwargs.pop("seed", None)
    CASES["count"] += 1
    try:
        (VectorEnv if vector else ShapeFormationEnv)(**kwargs)
    except ShapeformError as exc:
        assert "\n" not in str(exc)


# --- 8. command-line numbers ------------------------------------------------------------

flag_text = st.one_of(st.sampled_from(["1e12", "nan", "inf", "-1", "²", "٣", "0x10", "",
                                       "9" * 5000, "1_000", " 5", "1.5", "-0"]),
                      st.text(max_size=6))


@FUZZ
@given(flag=st.sampled_from(["--seed", "--episodes", "--max-steps", "--workers"]),
       value=flag_text)
def test_eval_flags_take_only_numbers_in_range(capsys, flag, value):
    argv = ["eval", "--shape", "line2", "--world", "3x3", "--episodes", "1", flag, value]
    capsys.readouterr()
    code = main(argv)
    assert_one_line(code, capsys.readouterr().err, expected=(0, 2))


# --- 9. resource abuse ------------------------------------------------------------------

@pytest.mark.parametrize("argv", [
    ["exact", "--shape", "square4", "--world", "7x7", "--max-size", str(10**12)],
    ["exact", "--shape", "square4", "--world", "7x7", "--max-size", str(10**15)],
    ["exact", "--shape", "line2", "--world", "3x3", "--optimize", "--restarts", str(10**9),
     "--out", "{tmp}/p.npz"],
    ["dpomdp", "export", "--shape", "line2", "--world", "100x100", "--out", "{tmp}/m.dpomdp"],
    ["eval", "--shape", "line2", "--world", "3x3", "--episodes", str(10**13)],
    ["train", "--shape", "line2", "--final-eval-episodes", str(10**13), "--out", "{tmp}/r"],
    ["eval", "--shape", "line2", "--world", "3x3", "--workers", str(10**20)],
])
def test_sizes_beyond_the_machine_are_refused_with_the_size(tmp_path, capsys, argv):
    err = cli(capsys, [a.format(tmp=tmp_path) for a in argv])
    assert re.search(r"[0-9]", err)


def test_vector_env_of_a_billion_instances_is_refused():
    with pytest.raises(ShapeformError, match="GiB"):
        VectorEnv("square4", "7x7", num_envs=10**9)


def test_workers_beyond_the_cores_are_capped_with_a_warning(capsys):
    err = cli(capsys, ["eval", "--shape", "line2", "--world", "3x3", "--episodes", "300",
                       "--backend", "processes", "--workers", "1000"], expected=(0,))
    assert "warning" in err and "1,000" in err


@pytest.mark.fuzz
@pytest.mark.parametrize("argv", [
    ["eval", "--shape", "line2", "--world", "3x3", "--episodes", str(10**12)],
    ["corner", "--policy", "{policy}", "--episodes", str(10**12)],
    ["train", "--shape", "line2", "--world", "3x3", "--iterations", "1", "--t-min", "1000",
     "--eval-episodes", "10", "--final-eval-episodes", str(10**12), "--out", "{tmp}/r",
     "--quiet"],
])
def test_a_huge_evaluation_streams_and_stops_on_ctrl_c(good_run, tmp_path, argv):
    names = {"policy": good_run / rundir.POLICY, "tmp": tmp_path}
    result = cli_process([a.format(**names) for a in argv], interrupt_after=15,
                         expected=(130,))
    assert "interrupted" in result.stderr


# --- 10. concurrency --------------------------------------------------------------------

def test_a_second_writer_is_refused_with_the_holders_pid(good_run, tmp_path, capsys):
    folder = copy_run(good_run, tmp_path)
    (folder / rundir.SUMMARY).unlink()
    with rundir.FolderLock(folder):
        err = cli(capsys, ["train", "--out", folder, "--resume", "--quiet"])
    assert f"process {os.getpid()}" in err
    (tmp_path / "s.toml").write_text("[grid]\nshape = ['line2']\n[config]\niterations = 1\n")
    with rundir.FolderLock(tmp_path / "sweep", "sweep"):
        err = cli(capsys, ["sweep", tmp_path / "s.toml", "--out", tmp_path / "sweep"])
    assert f"process {os.getpid()}" in err


def test_a_stale_lock_of_a_dead_process_is_taken_over(good_run, tmp_path, capsys):
    folder = copy_run(good_run, tmp_path)
    dead = subprocess.run([PYTHON, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (folder / rundir.LOCK).write_text(f"{dead}\n")
    cli(capsys, ["train", "--out", folder, "--resume", "--quiet"], expected=(0,))


@pytest.mark.fuzz
def test_two_new_runs_into_one_folder_one_is_refused(tmp_path):
    argv = [PYTHON, "-m", "shapeform", "train", "--shape", "line2", "--world", "5x5",
            "--iterations", "3", "--t-min", "20000", "--eval-episodes", "20",
            "--final-eval-episodes", "20", "--quiet", "--out", str(tmp_path / "run")]
    env = {**os.environ, "PYTHONPATH": SRC}
    procs = [subprocess.Popen(argv, env=env, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for p in procs:
        p.stderr.close()
    assert sorted(code for code, _ in results) == [0, 2], results
    rows = rundir.read_history(tmp_path / "run")
    assert [r["iteration"] for r in rows] == [1.0, 2.0, 3.0]


# --- 11. signals and crashes ------------------------------------------------------------

def descendants(root: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            children.setdefault(int(fields[1]), []).append(int(entry))
    found, stack = [], [root]
    while stack:
        for child in children.get(stack.pop(), []):
            found.append(child)
            stack.append(child)
    return found


def running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def start_two_worker_run(out: Path) -> tuple[subprocess.Popen, list[int]]:
    """A ring8 run on two worker processes, once its first iteration is recorded (its
    estimates long enough for the pool, which starts at the first of them)."""
    proc = subprocess.Popen(
        [*LIMITED, "train", "--shape", "ring8", "--world", "5x5", "--backend", "processes",
         "--workers", "2", "--estimate-steps", "2000000", "--time-limit", "600", "--quiet",
         "--out", str(out)],
        env={**os.environ, "PYTHONPATH": SRC}, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (out / rundir.HISTORY).is_file():
        time.sleep(0.2)
    family = descendants(proc.pid)
    assert len(family) >= 3, family  # the forkserver (or the tracker) and two workers
    return proc, family


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("signum", [
    signal.SIGKILL, pytest.param(signal.SIGTERM, marks=pytest.mark.fuzz),
    pytest.param(signal.SIGINT, marks=pytest.mark.fuzz)])
def test_no_process_of_a_run_outlives_its_parent(tmp_path, signum):
    proc, family = start_two_worker_run(tmp_path / "run")
    proc.send_signal(signum)
    proc.wait(timeout=60)
    deadline = time.time() + 5
    while time.time() < deadline and any(running(p) for p in family):
        time.sleep(0.1)
    err = proc.stderr.read()
    proc.stderr.close()
    assert not [p for p in family if running(p)]
    if signum != signal.SIGKILL:
        assert proc.returncode == 130 and "Traceback" not in err
        assert shown_lines(err) == [line for line in shown_lines(err) if "--resume" in line]


@pytest.mark.fuzz
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_worker_is_replaced_without_a_traceback(tmp_path):
    proc, family = start_two_worker_run(tmp_path / "run")
    server = [p for p in family if "forkserver" in Path(f"/proc/{p}/cmdline").read_text()
              and p not in {q for s in family for q in descendants(s)}]
    workers = descendants(server[0])
    assert len(workers) == 2, (family, server, workers)
    os.kill(workers[-1], signal.SIGKILL)
    rows = len(rundir.read_history(tmp_path / "run"))
    deadline = time.time() + 90
    while time.time() < deadline and len(rundir.read_history(tmp_path / "run")) <= rows:
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    err = proc.stderr.read()
    proc.stderr.close()
    assert "Traceback" not in err and "BrokenProcessPool" not in err, err
    assert len(rundir.read_history(tmp_path / "run")) > rows
    assert proc.returncode == 130


# --- 12. the Ray backend: no Ray, or no cluster at the address ---------------------------

RAY_COMMANDS = [["train", "--shape", "line2", "--world", "3x3", "--iterations", "1"],
                ["train", "--curriculum", "{curriculum}"], ["sweep", "{sweep}"]]


def _ray_argv(tmp_path: Path, command: list[str]) -> list[str]:
    (tmp_path / "c.toml").write_text("[config]\nshape = 'line2'\n[[stage]]\n"
                                     "world = '3x3'\niterations = 1\n")
    (tmp_path / "s.toml").write_text("[grid]\nshape = ['line2']\n[config]\niterations = 1\n")
    names = {"curriculum": tmp_path / "c.toml", "sweep": tmp_path / "s.toml"}
    return [part.format(**names) for part in command] + [
        "--out", str(tmp_path / "out"), "--backend", "ray", "--quiet"]


@pytest.mark.parametrize("command", RAY_COMMANDS)
def test_the_ray_backend_without_ray_is_refused_in_one_line(tmp_path, capsys, monkeypatch,
                                                            command):
    monkeypatch.setitem(sys.modules, "ray", None)      # import ray: ImportError
    assert "needs Ray" in cli(capsys, _ray_argv(tmp_path, command))
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("address", ["127.0.0.1:1", "no-such-host.invalid:6379"])
@pytest.mark.parametrize("command", RAY_COMMANDS)
def test_an_unreachable_ray_address_is_refused_in_one_line_at_once(tmp_path, capsys,
                                                                   monkeypatch, command,
                                                                   address):
    """``ray.init`` on an address where nothing listens retries for minutes (over 10 here)
    and ignores SIGTERM meanwhile: the address is tried first."""
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        pytest.skip("a Ray instance is already up in this process")
    monkeypatch.setenv("RAY_ADDRESS", address)
    began = time.perf_counter()
    err = cli(capsys, _ray_argv(tmp_path, command))
    assert f"cannot reach Ray at {address}" in err and "RAY_ADDRESS" in err
    assert time.perf_counter() - began < 10
    assert not (tmp_path / "out").exists()


# --- memory of the in-process cases ------------------------------------------------------

def test_the_in_process_cases_stayed_under_1_gib():
    """``ru_maxrss`` (KiB on Linux) is this process's peak resident memory so far: every
    in-process case above ran within it."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    assert peak < GIB, peak
