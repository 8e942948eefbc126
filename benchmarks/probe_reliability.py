"""Hostile probes of issue 24 against the CLIs: bad agents, bad model directories, bad scenario
files, bad flags, racing and stopped runners, killed runners. Counts what the issue's targets
count:

- **hangs**: a probe still running after its timeout (it is then killed);
- **duplicates counted**: episodes that count more than once in a run's ``episodes.csv`` (the
  rows the summary is computed from); duplicate *lines* in ``episodes.jsonl`` are reported too;
- **silent ends**: an agent fault that did not end with exit 1, every episode accounted for (an
  error record each) and a summary; or any probe that ended without its documented exit code;
- **orphans**: processes of a probe (found by a marker in their environment) alive 5 s after it
  ended;
- **over-limit reads**: a probe on a model directory under 1 MiB whose peak memory grew by more
  than 1 GiB; a file read past its limit shows up here (and as a wrong exit code);
- **wrong exit codes**: not the code ``docs/leaderboard.md`` documents (2 = input fault, with one
  line on stderr naming the field).

Run: ``python benchmarks/probe_reliability.py [--quick] [--only NAME]`` (prints one line per
failed probe and the counts; exit 1 when any target is missed). Each probe runs in a process
forked from this one (imports done once), so the ~240 probes take a few minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import zipfile
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(Path(__file__).resolve().parent)]

MODEL = sorted((ROOT / "models" / "ppo" / "TractorAvoid-v0").glob("seed*"))
QUICK = ["--resamples", "50", "--no-progress", "--no-plots"]
GIB_KB = 1 << 20  # ru_maxrss is in kB on Linux


@dataclass
class Probe:
    name: str
    run: Callable[[Path], int]  # in the forked child; returns the exit code
    expect: int  # documented exit code
    timeout_s: float = 60.0
    one_line: bool = False  # exit 2: exactly one line on stderr
    words: tuple[str, ...] = ()  # ... that contains these
    check: Callable[[Path, str], list[str]] | None = None  # after the run: problems found
    model_dir: bool = False  # a model directory under 1 MiB: memory counted
    kind: str = "input"


@dataclass
class Result:
    probe: Probe
    rc: int | None
    seconds: float
    err: str
    rss_kb: int
    orphans: int
    problems: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------------------- runner
def _marked(marker: str) -> list[int]:
    """Live processes whose environment holds ``marker``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            if marker.encode() not in (d / "environ").read_bytes():
                continue
            if (d / "stat").read_text().rsplit(")", 1)[1].split()[0] == "Z":
                continue
        except OSError:
            continue
        out.append(int(d.name))
    return out


def run_probe(p: Probe, work: Path) -> Result:
    d = work / p.name.replace("/", "_")
    d.mkdir(parents=True, exist_ok=True)
    marker = f"TG_PROBE={os.getpid()}-{p.name}"
    err_path = d / "stderr.txt"
    # this process's resident memory now (kB): where a forked child's peak starts from
    base_rss = int(Path("/proc/self/statm").read_text().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:  # the child: the probe, its output to files
        rc = 3
        try:
            os.environ["TG_PROBE"] = marker.split("=", 1)[1]
            os.setpgrp()
            fd_out = os.open(d / "stdout.txt", os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            fd_err = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(fd_out, 1)
            os.dup2(fd_err, 2)
            sys.stdout = io.TextIOWrapper(os.fdopen(1, "wb", 0), write_through=True)
            sys.stderr = io.TextIOWrapper(os.fdopen(2, "wb", 0), write_through=True)
            os.chdir(d)
            rc = int(p.run(d))
        except SystemExit as exc:
            rc = exc.code if isinstance(exc.code, int) else 1
        except BaseException as exc:  # a crash of the probe itself
            print(f"probe crashed: {type(exc).__name__}: {exc}", file=sys.stderr)
            rc = 99
        finally:
            with_flush = getattr(sys.stderr, "flush", None)
            if with_flush:
                with_flush()
            os._exit(rc)
    rc = None
    rss = 0
    while True:
        got, status, usage = os.wait4(pid, os.WNOHANG)
        if got:
            rc = os.waitstatus_to_exitcode(status)
            rss = usage.ru_maxrss
            break
        if time.monotonic() - t0 > p.timeout_s:
            with_kill = [pid, *_marked(marker)]
            for q in with_kill:
                try:
                    os.kill(q, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            os.waitpid(pid, 0)
            break
        time.sleep(0.05)
    seconds = time.monotonic() - t0
    deadline = time.monotonic() + 5.0
    left = _marked(marker)
    while left and time.monotonic() < deadline:
        time.sleep(0.2)
        left = _marked(marker)
    for q in left:  # count them, then clean up
        try:
            os.kill(q, signal.SIGKILL)
        except ProcessLookupError:
            pass
    err = err_path.read_text(errors="replace") if err_path.is_file() else ""
    res = Result(p, rc, seconds, err, max(0, rss - base_rss), len(left))
    if rc is None:
        res.problems.append(f"hang (> {p.timeout_s:.0f} s)")
    elif rc != p.expect:
        res.problems.append(f"exit {rc}, documented {p.expect}: {err.strip()[-300:]!r}")
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if rc == 2 and p.one_line and len(lines) != 1:
        res.problems.append(f"exit 2 with {len(lines)} lines on stderr: {err[-300:]!r}")
    if rc == p.expect and p.words and not all(w in err for w in p.words):
        res.problems.append(f"stderr lacks {p.words}: {err.strip()[-300:]!r}")
    if "Traceback" in err and p.expect == 2:
        res.problems.append("traceback on stderr")
    if rc is not None and p.check is not None:
        res.problems.extend(p.check(d, err))
    if left:
        res.problems.append(f"{len(left)} orphan process(es)")
    if p.model_dir and res.rss_kb > GIB_KB:
        res.problems.append(f"peak memory +{res.rss_kb / 1e6:.2f} GB from a < 1 MiB model dir")
    return res


# ------------------------------------------------------------------------------------ helpers
def lb(*argv: str) -> Callable[[Path], int]:
    def run(d: Path) -> int:
        from baselines.evaluation.leaderboard import main

        return main(list(argv))

    return run


def lb_run(agents: str, *extra: str, episodes: int = 2) -> Callable[[Path], int]:
    return lambda d: lb(
        "--agents", agents, "--split", "val", "--episodes", str(episodes), "--out",
        str(d / "out"), *QUICK, *extra,
    )(d)  # fmt: skip


def accounted(n_records: int, n_failed: int) -> Callable[[Path, str], list[str]]:
    """An agent fault: every episode has a record, the failed ones an error record, and the
    summary exists (no silent end), and nothing counts twice."""

    def check(d: Path, err: str) -> list[str]:
        from baselines.evaluation.leaderboard import read_records

        out = d / "out"
        recs = read_records(out / "episodes.jsonl")
        bad = []
        if len(recs) != n_records:
            bad.append(f"silent end: {len(recs)} records, expected {n_records}")
        fails = sum(1 for r in recs if r.get("error"))
        if fails != n_failed:
            bad.append(f"silent end: {fails} error records, expected {n_failed}")
        if not (out / "summary.json").is_file():
            bad.append("silent end: no summary.json")
        bad.extend(_dups(out))
        return bad

    return check


def _dups(out: Path) -> list[str]:
    import csv

    p = out / "episodes.csv"
    if not p.is_file():
        return []
    with p.open() as fh:
        rows = [(r["agent"], r["member"], r["index"]) for r in csv.DictReader(fh)]
    n = len(rows) - len(set(rows))
    return [f"duplicates counted: {n}"] if n else []


def model_copy(d: Path) -> Path:
    m = d / "model"
    if not m.exists():
        shutil.copytree(MODEL[0], m)
        for extra in ("safe_load_check.npz", "evaluations.npz", "learning_curve.png"):
            (m / extra).unlink(missing_ok=True)
    return m


def npz_member(name: str, shape: tuple, data: bytes, descr: str = "<f4") -> tuple[str, bytes]:
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, {"descr": descr, "fortran_order": False,
                                               "shape": shape})  # fmt: skip
    return f"{name}.npy", hdr.getvalue() + data


def write_zip(path: Path, members: list[tuple[str, bytes]]) -> None:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in members:
            z.writestr(name, data)


def inflating_npz(path: Path, n_bytes: int) -> None:
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        hdr, {"descr": "<f4", "fortran_order": False, "shape": (n_bytes // 4,)}
    )
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        with z.open("param/mlp_extractor.policy_net.0.weight.npy", "w", force_zip64=True) as fh:
            fh.write(hdr.getvalue())
            chunk = bytes(1 << 24)
            for _ in range(n_bytes // len(chunk)):
                fh.write(chunk)


BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n" + "".join(
    f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("bcdefgh", "cdefghi")
)


def model_probe(name: str, mutate: Callable[[Path], None], *words: str) -> Probe:
    def run(d: Path) -> int:
        m = model_copy(d)
        mutate(m)
        return lb_run(f"sb3:{m}", episodes=1)(d)

    return Probe(f"model/{name}", run, 2, 60, True, words, model_dir=True, kind="model")


def _json_edit(fn: Callable[[dict], None]) -> Callable[[Path], None]:
    def mutate(m: Path) -> None:
        meta = json.loads((m / "agent.json").read_text())
        fn(meta)
        (m / "agent.json").write_text(json.dumps(meta))

    return mutate


def _set_arch(arch) -> Callable[[dict], None]:
    def f(meta: dict) -> None:
        meta["policy_kwargs"]["net_arch"] = arch

    return f


# ------------------------------------------------------------------------------------- probes
def probes(quick: bool) -> list[Probe]:
    from tractor_gym.vehicle import REALISM_MAX, Realism

    out: list[Probe] = []
    # 1. realism: absurd values are refused with the valid range (exit 2, one line)
    fields = [*REALISM_MAX, "steer_rate_max_rps", "slip_bias_rad"]
    values = [1e9, -1.0, "NaN", "Infinity", "x", True, 1e300, -1e9]
    for f in fields:
        for v in values:
            val = float(v) if v in ("NaN", "Infinity") else v
            try:
                Realism(**{f: tuple([val, 0.0]) if f == "antenna_offset_m" else val})
                continue  # a valid value: not a probe of bad input
            except (ValueError, TypeError):
                pass
            js = json.dumps({f: [v, 0.0] if f == "antenna_offset_m" else v})
            js = js.replace('"NaN"', "NaN").replace('"Infinity"', "Infinity")
            out.append(Probe(f"realism/{f}={v}", lb_run("paper", "--realism", js, episodes=1),
                             2, 60, True, (f,)))  # fmt: skip
    # 2. agents whose code misbehaves: error records, the run goes on (jobs 1 and 2)
    agent_faults = [
        ("SleepyAgent", "timeout"), ("StubbornAgent", "timeout"), ("ExitingAgent", "act"),
        ("InterruptingAgent", "reset"), ("RaisingAgent", "act"), ("NaNAgent", "step"),
        ("NoneAgent", "step"), ("probe_agents:ResetSleeper", "timeout"),
        ("probe_agents:GenExit", "act"), ("probe_agents:BusyC", "timeout"),
        ("probe_agents:ExitInReset", "reset"), ("probe_agents:SlowEpisode", "timeout"),
        ("probe_agents:OsExit", "worker"), ("probe_agents:BadAction", "step"),
    ]  # fmt: skip
    for cls, _phase in agent_faults:
        spec = cls if ":" in cls else (
            f"test_runner_faults:{cls}" if cls in ("SleepyAgent", "StubbornAgent",
                                                   "ExitingAgent", "InterruptingAgent")
            else f"test_faults:{cls}")  # fmt: skip
        for jobs in ("1", "2"):
            out.append(Probe(
                f"agent/{cls.split(':')[-1]}/jobs{jobs}",
                lb_run(f"paper,{spec}", "--jobs", jobs, "--step-budget", "1",
                       "--episode-budget", "4"),
                1, 120, False, ("episodes failed",), accounted(4, 2), kind="agent",
            ))  # fmt: skip
    # 3. agent specs and constructors that are input faults (exit 2, one line)
    bad_specs = [
        ("../x:Y", "module:Class"), ("/abs/x:Y", "module:Class"), ("x.y:", "module:Class"),
        (":Y", "module:Class"), ("os:system", "not a class"), ("nosuchmod:Y", "cannot import"),
        ("test_runner_faults:IntNameAgent", "name must be a string"),
        ("probe_agents:BytesName", "name must be a string"),
        ("probe_agents:InitExit", "raised SystemExit"),
        ("probe_agents:InitRaise", "raised RuntimeError"),
        ("probe_agents_import_exit:Agent", "cannot import"),
        ("probe_agents:ParamsExit", "params()"),
        ("sb3:/nonexistent", "sb3"), ("nosuch", "unknown agent"),
        ("paper,paper", "listed twice"), ("", "--agents is empty"),
    ]  # fmt: skip
    for spec, word in bad_specs:
        out.append(Probe(f"spec/{spec or 'empty'}", lb_run(spec), 2, 60, True, (word,)))
    # 4. flags
    flags = [
        (["--resamples", "0"], "--resamples"), (["--resamples", "-5"], "--resamples"),
        (["--gallery", "-1"], "--gallery"), (["--seed", "-1"], "--seed"),
        (["--step-budget", "-1"], "--step-budget"), (["--step-budget", "nan"], "--step-budget"),
        (["--episode-budget", "-3"], "--episode-budget"),
        (["--step-budget", "inf"], "budget.step_s"), (["--jobs", "0"], "jobs"),
        (["--episodes", "0"], "episodes"), (["--episodes", "1000"], "episodes"),
        (["--shard", "5/2"], "--shard"), (["--shard", "x"], "--shard"),
        (["--split", "nope"], "split"), (["--vehicle", "nope"], "vehicle"),
        (["--realism", "{oops"], "--realism"), (["--realism", "nope"], "realism"),
        (["--realism", '{"nope": 1}'], "nope"), (["--overwrite", "--resume"], "exclude"),
        (["--backend", "ray", "--jobs", "0"], ""),
    ]  # fmt: skip
    for extra, word in flags:
        expect = 2
        words = (word,) if word else ()
        if extra[:2] == ["--backend", "ray"]:
            continue  # needs ray
        out.append(Probe(f"flag/{' '.join(extra)}", lb_run("paper", *extra, episodes=1), expect,
                         60, True, words))  # fmt: skip

    # 5. model directories (each < 1 MiB): bounded reads, exit 2, memory counted
    def write(name: str, text: str) -> Callable[[Path], None]:
        def mutate(m: Path) -> None:
            (m / "config.yaml").unlink(missing_ok=True)
            (m / name).write_text(text)

        return mutate

    def inflate(m: Path) -> None:
        inflating_npz(m / "policy.npz", 1_400_000_000)

    def sparse(name: str, size: int) -> Callable[[Path], None]:
        def mutate(m: Path) -> None:
            with (m / name).open("r+b" if (m / name).exists() else "wb") as fh:
                fh.truncate(size)

        return mutate

    def members(*ms) -> Callable[[Path], None]:
        return lambda m: write_zip(m / "policy.npz", list(ms))

    models = [
        ("env-alias-bomb", write("env_config.yaml", BOMB), "alias"),
        ("env-python-tag", write("env_config.yaml", "a: !!python/object/apply:os.system [ls]\n"),
         "cannot parse YAML"),
        ("env-list", write("env_config.yaml", "[1, 2]\n"), "mapping"),
        ("env-deep", write("env_config.yaml", "[" * 5000 + "]" * 5000), "nesting"),
        ("env-2mb", write("env_config.yaml", "#" * 2_100_000), "max_file_bytes"),
        ("env-dup-keys", write("env_config.yaml", "a: 1\na: 2\n"), "duplicate key"),
        ("env-not-utf8", lambda m: ((m / "config.yaml").unlink(missing_ok=True),
                                    (m / "env_config.yaml").write_bytes(b"\xff\xfe\x00bad")),
         "UTF-8"),
        ("config-alias-bomb", write("config.yaml", BOMB), "alias"),
        ("config-hyperparams-list", write("config.yaml", "hyperparams: [1]\n"), "hyperparams"),
        ("config-env-config-str", write("config.yaml", "hyperparams: {env_config: x}\n"),
         "env_config"),
        ("arch-20000", _json_edit(_set_arch([20000, 20000])), "net_arch"),
        ("arch-dict-huge", _json_edit(_set_arch({"pi": [64, 64], "vf": [10**7]})), "net_arch"),
        ("arch-negative", _json_edit(_set_arch([64, -1])), "net_arch"),
        ("arch-float", _json_edit(_set_arch([64.5, 64])), "net_arch"),
        ("arch-str", _json_edit(_set_arch("big")), "net_arch"),
        ("discrete-huge", _json_edit(lambda j: j.update(action_space={"type": "Discrete",
                                                                      "n": 10**9})),
         "net_arch"),
        ("space-missing", _json_edit(lambda j: j.pop("observation_space")), "spaces"),
        ("space-object-dtype", _json_edit(lambda j: j["observation_space"].update(dtype="O")),
         "numeric"),
        ("class-not-allowed", _json_edit(lambda j: j.update(policy_class="builtins:eval")),
         "policy_class"),
        ("kwarg-class", _json_edit(lambda j: j["policy_kwargs"].update(
            activation_fn={"class": "os.system"})), "allow-list"),
        ("agent-json-2mb", sparse("agent.json", 2_100_000), "max_file_bytes"),
        ("agent-json-deep", lambda m: (m / "agent.json").write_text("[" * 100000), "nesting"),
        ("agent-json-junk", lambda m: (m / "agent.json").write_text("{nope"), "JSON"),
        ("npz-inflates-1.4GB", inflate, "max_npz_uncompressed_bytes"),
        ("npz-3GB-sparse", sparse("policy.npz", 3_000_000_000), "max_npz_bytes"),
        ("npz-lying-header", members(npz_member("param/x", (10**7,), bytes(40))),
         "does not match"),
        ("npz-object", members(npz_member("param/x", (1,), b"\x80\x04K\x01.", "|O")),
         "not numeric"),
        ("npz-junk", lambda m: (m / "policy.npz").write_bytes(b"junk" * 100), "npz"),
        ("npz-many", members(*[npz_member(f"a{i}", (0,), b"") for i in range(5000)]),
         "max_npz_arrays"),
        ("npz-missing-param", lambda m: write_zip(m / "policy.npz", [
            npz_member("space/observation/low", (79,), bytes(316)),
            npz_member("space/observation/high", (79,), bytes(316)),
            npz_member("space/action/low", (2,), bytes(8)),
            npz_member("space/action/high", (2,), bytes(8))]), "net_arch"),
        ("vecnorm-inflates", lambda m: inflating_npz(m / "vecnormalize.npz", 1_400_000_000),
         "max_npz_uncompressed_bytes"),
        ("vecnorm-shape", lambda m: np.savez(m / "vecnormalize.npz", obs_mean=np.zeros(3),
                                            obs_var=np.ones(3), obs_count=np.ones(()),
                                            ret_mean=np.zeros(()), ret_var=np.ones(()),
                                            ret_count=np.ones(())), "obs_mean"),
        ("fifo-config", lambda m: ((m / "config.yaml").unlink(missing_ok=True),
                                   os.mkfifo(m / "env_config.yaml")), "regular file"),
    ]  # fmt: skip
    if MODEL:
        for name, mutate, word in models:
            out.append(model_probe(name, mutate, word))

    # 6. scenario files: paths stay in the folder; errors quote short printable excerpts
    def scen_probe(name: str, csv_rel: str, prepare: Callable[[Path], None] | None,
                   word: str, env: dict | None = None) -> Probe:  # fmt: skip
        def run(d: Path) -> int:
            from tractor_gym.cli import main

            os.environ.update(env or {})
            s = d / "scen"
            s.mkdir(exist_ok=True)
            if prepare is not None:
                prepare(s)
            (s / "s.yaml").write_text(json.dumps(
                {"track": {"csv": csv_rel}, "worked_side": "left", "obstacles": []}))
            return main(["plan", str(s / "s.yaml")])

        def check(d: Path, err: str) -> list[str]:
            leak = "s" * 60 in err  # more than a short excerpt of the secret
            long = max((len(ln) for ln in err.splitlines()), default=0) > 600
            return ["leak: file content in the error"] * leak + [
                f"error line of {max(len(x) for x in err.splitlines())} chars"] * long

        return Probe(f"scenario/{name}", run, 2, 30, True, (word,), check)

    secret = "TG_PROBE_SECRET=" + "s" * 3000
    os.environ["TG_PROBE_SECRET"] = "s" * 3000
    scenarios = [
        ("environ", "/proc/self/environ", None, "outside the scenario's folder", None),
        ("environ-allowed", "/proc/self/environ", None, "track.csv",
         {"TRACTOR_GYM_ALLOW_OUTSIDE_PATHS": "1"}),
        ("dotdot", "../x.csv", None, "outside", None),
        ("abs-etc", "/etc/passwd", None, "outside", None),
        ("symlink-out", "l.csv", lambda s: (s / "l.csv").symlink_to("/proc/self/environ"),
         "outside", None),
        ("dev-zero", "/dev/zero", None, "outside", None),
        ("dev-zero-allowed", "/dev/zero", None, "regular file",
         {"TRACTOR_GYM_ALLOW_OUTSIDE_PATHS": "1"}),
        ("fifo", "f.csv", lambda s: os.mkfifo(s / "f.csv"), "regular file", None),
        ("dir", "sub", lambda s: (s / "sub").mkdir(), "regular file", None),
        ("missing", "nope.csv", None, "not found", None),
        ("secret-header", "h.csv", lambda s: (s / "h.csv").write_text(f"{secret}\n0,0\n"),
         "missing column", None),
        ("secret-value", "v.csv", lambda s: (s / "v.csv").write_text(f"x,y\n0,0\n{secret},1\n"),
         "not a number", None),
        ("nul-bytes", "n.csv", lambda s: (s / "n.csv").write_bytes(b"x,y\n0,\x00\x00\n1,1\n"),
         "track.csv", None),
        ("binary", "b.csv", lambda s: (s / "b.csv").write_bytes(os.urandom(4096)), "track.csv",
         None),
        ("huge", "big.csv", lambda s: (s / "big.csv").write_text("x,y\n" + "1,1\n" * 400_000),
         "max_file_bytes", None),
        ("rows", "r.csv", lambda s: (s / "r.csv").write_text("x,y\n" + "1,1\n" * 30_000),
         "max_track_points", None),
        ("wide-field", "w.csv", lambda s: (s / "w.csv").write_text("x,y\n" + "9" * 900_000
                                                                    + ",1\n0,0\n"),
         "track.csv", None),
    ]  # fmt: skip
    for name, rel, prep, word, env in scenarios:
        out.append(scen_probe(name, rel, prep, word, env))

    # 7. scenario YAML itself
    def yaml_probe(name: str, text: str | bytes, word: str) -> Probe:
        def run(d: Path) -> int:
            from tractor_gym.cli import main

            p = d / "s.yaml"
            p.write_bytes(text if isinstance(text, bytes) else text.encode())
            return main(["plan", str(p)])

        return Probe(f"scenario-file/{name}", run, 2, 30, True, (word,))

    for name, text, word in [
        ("alias-bomb", BOMB, "alias"), ("python-tag", "a: !!python/name:os.system\n", "YAML"),
        ("deep", "[" * 50_000, "nesting"), ("dup", "track: 1\ntrack: 2\n", "duplicate"),
        ("big", "#" * 1_100_000, "max_file_bytes"), ("list", "[1]\n", "mapping"),
        ("not-utf8", b"\xff\xfe\xfd", "UTF-8"), ("long-key", "k" * 500_000 + ": 1\n", "cannot parse YAML"),
    ]:  # fmt: skip
        out.append(yaml_probe(name, text, word))

    # 8. gallery and merge
    def with_run(then: Callable[[Path], int]) -> Callable[[Path], int]:
        def run(d: Path) -> int:
            rc = lb_run("paper", episodes=2)(d)
            assert rc == 0, rc
            sys.stderr.flush()
            os.ftruncate(2, 0)  # only the probed command's own output counts
            os.lseek(2, 0, os.SEEK_SET)
            return then(d)

        return run

    for name, argv, word in [
        ("indices-99999", ["--indices", "99999"], "not among"),
        ("indices-junk", ["--indices", "a,b"], "comma list"),
        ("indices-empty", ["--indices", ","], "empty"),
        ("max-0", ["--max", "0"], "--max"),
    ]:
        out.append(Probe(f"gallery/{name}", with_run(
            lambda d, argv=argv: lb("gallery", str(d / "out"), *argv)(d)), 2, 90, True, (word,)))
    for name, content, word in [("not-a-run", None, "not a leaderboard run"),
                                ("run-json-list", "[1]", "mapping"),
                                ("run-json-junk", "{", "JSON")]:  # fmt: skip
        def prep(d: Path, content=content) -> Path:
            g = d / "g"
            g.mkdir(exist_ok=True)
            if content is not None:
                (g / "run.json").write_text(content)
            return g

        out.append(Probe(f"gallery/{name}",
                         lambda d, prep=prep: lb("gallery", str(prep(d)))(d), 2, 30, True,
                         (word,)))  # fmt: skip
        out.append(Probe(f"merge/{name}",
                         lambda d, prep=prep: lb("merge", str(d / "m"), str(prep(d)))(d), 2,
                         30, True, (word,) if content else ("run.json",)))  # fmt: skip

    # 9. train_ppo input faults
    def tp(*argv: str) -> Callable[[Path], int]:
        def run(d: Path) -> int:
            from baselines.training.train_ppo import main

            return main([*argv, "--out", str(d / "r")] if "--resume" not in argv else list(argv))

        return run

    def from_run(text: str) -> Callable[[Path], int]:
        def run(d: Path) -> int:
            (d / "c.yaml").write_text(text)
            return tp("--from-run", str(d / "c.yaml"))(d)

        return run

    for name, fn, word in [
        ("n_envs=0", tp("--set", "n_envs=0"), "n_envs"),
        ("n_envs=-2", tp("--set", "n_envs=-2"), "n_envs"),
        ("n_envs=x", tp("--set", "n_envs=x"), "n_envs"),
        ("batch_size=0", tp("--set", "batch_size=0"), "batch_size"),
        ("n_steps=1.5", tp("--set", "n_steps=1.5"), "n_steps"),
        ("set-alias", tp("--set", "env_config=&a [*a]"), "YAML"),
        ("set-no-eq", tp("--set", "n_envs"), "KEY=VALUE"),
        ("cli-n-envs-0", tp("--n-envs", "0"), "n_envs"),
        ("from-run-text", from_run("just: text\n"), "not a training run"),
        ("from-run-list", from_run("[1, 2]\n"), "mapping"),
        ("from-run-python", from_run("a: !!python/name:os.system\n"), "YAML"),
        ("from-run-bomb", from_run(BOMB), "alias"),
        ("from-run-bad-hp", from_run("env_id: X\nseed: 0\nhyperparams: {n_envs: 0}\n"),
         "n_envs"),
        ("from-run-missing", lambda d: tp("--from-run", str(d / "nope.yaml"))(d), "nope.yaml"),
        ("resume-not-run", lambda d: tp("--resume", str(d))(d), "no PPO run"),
    ]:  # fmt: skip
        out.append(Probe(f"train_ppo/{name}", fn, 2, 60, True, (word,)))

    # 10. runners racing for one run directory, stopped runners, killed runners
    trials = 3 if quick else 8
    for t in range(trials):
        out.append(Probe(f"lock/two-resumers-on-a-stale-lock/{t}", two_resumers, 0, 300,
                         check=race_check, kind="lock"))  # fmt: skip
    for t in range(1 if quick else 2):
        out.append(Probe(f"lock/sigstop-past-timeout/{t}", sigstopped, 0, 300, check=race_check,
                         kind="lock"))  # fmt: skip
    out.append(Probe("lock/future-heartbeat", future_heartbeat, 0, 120, kind="lock"))
    for jobs in ("1", "2"):
        out.append(Probe(f"orphans/kill-9/jobs{jobs}", lambda d, j=jobs: killed(d, j, "KILL"),
                         0, 120, kind="orphan"))  # fmt: skip
        out.append(Probe(f"orphans/sigterm/jobs{jobs}", lambda d, j=jobs: killed(d, j, "TERM"),
                         0, 120, kind="orphan"))  # fmt: skip
        out.append(Probe(f"ctrl-c/jobs{jobs}", lambda d, j=jobs: ctrl_c(d, j), 0, 120,
                         kind="orphan"))  # fmt: skip
    return out


# ----------------------------------------------------------------------- multi-process probes
def _spawn(d: Path, *argv: str, **env: str) -> subprocess.Popen:
    e = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path[:3]), **env)
    return subprocess.Popen([sys.executable, "-m", "baselines.leaderboard", *argv],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=e,
                            cwd=d)  # fmt: skip


def _stale_lock(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    lock = out / ".lock"
    lock.write_text(json.dumps({"host": "gone-node", "pid": 1, "token": "old"}))
    t = time.time() - 120
    os.utime(lock, (t, t))


def two_resumers(d: Path) -> int:
    """Two --resume runners released at the same instant on a stale lock."""
    out = d / "out"
    args = ["--agents", "paper", "--split", "val", "--episodes", "4", "--out", str(out),
            "--resume", *QUICK]  # fmt: skip
    _stale_lock(out)
    ps = [_spawn(d, *args), _spawn(d, *args)]
    rcs = sorted(p.wait(240) for p in ps)
    for p in ps:
        sys.stderr.write(p.stderr.read())
    print(f"exit codes {rcs}", file=sys.stderr)
    return 0 if rcs == [0, 2] else 10 + rcs[0] * 3 + rcs[1]


def sigstopped(d: Path) -> int:
    out = d / "out"
    env = {"TRACTOR_GYM_LOCK_STALE_S": "3"}
    args = ["--agents", "paper", "--split", "val", "--episodes", "6", "--out", str(out), *QUICK]
    a = _spawn(d, *args, **env)
    jsonl = out / "episodes.jsonl"
    t0 = time.monotonic()
    while not (jsonl.is_file() and jsonl.read_text().count("\n") >= 1):
        if time.monotonic() - t0 > 120 or a.poll() is not None:
            a.kill()
            return 20
        time.sleep(0.1)
    os.kill(a.pid, signal.SIGSTOP)
    time.sleep(4.0)
    b = _spawn(d, *args, "--resume", **env)
    rc_b = b.wait(240)
    os.kill(a.pid, signal.SIGCONT)
    rc_a = a.wait(120)
    err_a = a.stderr.read()
    print(err_a[-500:], b.stderr.read()[-500:], file=sys.stderr)
    return 0 if (rc_b == 0 and rc_a == 2 and "lost its lock" in err_a) else 30 + rc_a


def race_check(d: Path, err: str) -> list[str]:
    from baselines.evaluation.leaderboard import read_records

    recs = read_records(d / "out" / "episodes.jsonl")
    keys = [(r["agent"], r["index"]) for r in recs]
    bad = _dups(d / "out")
    if len(keys) != len(set(keys)):
        RACE_LINES.append(len(keys) - len(set(keys)))
    if len(set(keys)) == 0:
        bad.append("no records")
    return bad


RACE_LINES: list[int] = []


def future_heartbeat(d: Path) -> int:
    out = d / "out"
    _stale_lock(out)
    t = time.time() + 1e6
    os.utime(out / ".lock", (t, t))
    p = _spawn(d, "--agents", "paper", "--split", "val", "--episodes", "1", "--out", str(out),
               "--resume", *QUICK)  # fmt: skip
    return p.wait(100)


def _below(pid: int) -> set[int]:
    kids: dict[int, list[int]] = {}
    for q in Path("/proc").iterdir():
        if q.name.isdigit():
            try:
                ppid = int((q / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError):
                continue
            kids.setdefault(ppid, []).append(int(q.name))
    found, todo = set(), [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            found.add(c)
            todo.append(c)
    return found


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def killed(d: Path, jobs: str, sig: str) -> int:
    """A runner (agents that sleep in act) killed with SIGKILL or SIGTERM: no process left."""
    p = _spawn(d, "--agents", "test_runner_faults:SleepyAgent,paper", "--split", "val",
               "--episodes", "4", "--jobs", jobs, "--out", str(d / "out"), "--step-budget",
               "600", *QUICK)  # fmt: skip
    t0 = time.monotonic()
    while len(_below(p.pid)) < (3 if jobs == "2" else 1):
        if time.monotonic() - t0 > 60 or p.poll() is not None:
            p.kill()
            return 40
        time.sleep(0.2)
    time.sleep(2.0)
    below = _below(p.pid)
    os.kill(p.pid, getattr(signal, f"SIG{sig}"))
    p.wait(30)
    t0 = time.monotonic()
    while any(_running(q) for q in below) and time.monotonic() - t0 < 15:
        time.sleep(0.2)
    alive = [q for q in below if _running(q)]
    print(f"{len(below)} processes below the runner, {len(alive)} alive after", file=sys.stderr)
    return 0 if not alive else 50


def ctrl_c(d: Path, jobs: str) -> int:
    """The user's Ctrl-C (SIGINT to the runner): exit 130, the summary so far, no process left."""
    out = d / "out"
    p = _spawn(d, "--agents", "paper,test_runner_faults:SleepyAgent", "--split", "val",
               "--episodes", "3", "--jobs", jobs, "--out", str(out), "--step-budget", "600",
               *QUICK)  # fmt: skip
    jsonl = out / "episodes.jsonl"
    t0 = time.monotonic()
    while not (jsonl.is_file() and jsonl.read_text().count("\n") >= 1):
        if time.monotonic() - t0 > 90 or p.poll() is not None:
            p.kill()
            return 60
        time.sleep(0.2)
    time.sleep(1.0)
    below = _below(p.pid)
    p.send_signal(signal.SIGINT)
    rc = p.wait(60)
    time.sleep(1.0)
    alive = [q for q in below if _running(q)]
    ok = rc == 130 and (out / "summary.json").is_file() and not alive
    print(f"exit {rc}, summary {(out / 'summary.json').is_file()}, alive {alive}",
          file=sys.stderr)  # fmt: skip
    return 0 if ok else 70


# ---------------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer race trials")
    ap.add_argument(
        "--only", default=None, help="comma list: run the probes whose name contains one of these"
    )
    ap.add_argument("--keep", action="store_true", help="keep the probes' directories")
    args = ap.parse_args(argv)
    import baselines.evaluation.leaderboard
    import baselines.training.train_ppo  # noqa: F401
    import tractor_gym.cli  # noqa: F401

    only = None if args.only is None else [w for w in args.only.split(",") if w]
    ps = [p for p in probes(args.quick) if only is None or any(w in p.name for w in only)]
    work = Path(tempfile.mkdtemp(prefix="tg-probes-"))
    results: list[Result] = []
    t0 = time.monotonic()
    for i, p in enumerate(ps):
        r = run_probe(p, work)
        results.append(r)
        status = "ok" if not r.problems else "FAIL"
        print(f"[{i + 1}/{len(ps)}] {status} {p.name} (exit {r.rc}, {r.seconds:.1f} s)"
              + (f": {'; '.join(r.problems)}" if r.problems else ""), flush=True)  # fmt: skip
    count = Counter()
    for r in results:
        for prob in r.problems:
            key = ("hangs" if prob.startswith("hang") else "orphans" if "orphan" in prob
                   else "duplicates counted" if prob.startswith("duplicates")
                   else "silent ends" if prob.startswith("silent") else
                   "over-limit reads" if "peak memory" in prob else "wrong exit codes / messages")  # fmt: skip
            count[key] += 1
    orphan_probes = [r for r in results if r.probe.kind == "orphan"]
    count["orphans"] += sum(r.rc != 0 for r in orphan_probes if r.rc is not None)
    rss = max((r.rss_kb for r in results if r.probe.model_dir), default=0)
    print()
    print(f"{len(results)} probes in {time.monotonic() - t0:.0f} s "
          f"({Counter(r.probe.kind for r in results)})")  # fmt: skip
    for k in ("hangs", "duplicates counted", "silent ends", "orphans", "over-limit reads",
              "wrong exit codes / messages"):  # fmt: skip
        print(f"  {k}: {count[k]}")
    print(f"  duplicate lines written by racing runners (never counted): {sum(RACE_LINES)}")
    print(f"  largest peak-memory growth from a model directory: {rss / 1e3:.0f} MB")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if any(r.problems for r in results) else 0


if __name__ == "__main__":
    raise SystemExit(main())
