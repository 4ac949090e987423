"""The command line as a user meets it: help, Ctrl-C, overwrites, flag names in messages, reward files."""

from __future__ import annotations

import json
import re
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

import lere
from lere.cli import main

SRC = str(Path(lere.__file__).resolve().parents[1])

HANG_AFTER_20_CALLS = """
import numpy as np

WEIGHTS = {"global": {"se": 1.0}, "local": {"per": -1.0}}
CALLS = [0]


def global_terms(ctx):
    CALLS[0] += 1
    while CALLS[0] > 20:  # passes screening (8 check records), then hangs training
        CALLS[0] += 1
    return {"se": float(np.sum(ctx.se))}


def local_terms(ctx):
    return {"per": np.zeros(ctx.M)}
"""


def lere_cmd(*args: str, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.run([sys.executable, "-m", "lere", *args], capture_output=True, text=True, env=env,
                          timeout=kwargs.pop("timeout", 120), **kwargs)


def _default_sigint() -> None:
    # a shell starts background jobs with SIGINT ignored, and children inherit that: pytest run from `nohup ... &`
    # would hand the command an ignored SIGINT, which no terminal's Ctrl-C meets
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen(*args: str, cwd: Path) -> subprocess.Popen:
    # a session of its own, so that the test can send SIGINT to the whole group, as a terminal's Ctrl-C does
    return subprocess.Popen([sys.executable, "-m", "lere", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONPATH": SRC}, cwd=cwd, start_new_session=True,
                            preexec_fn=_default_sigint)


def wait_for(predicate, timeout: float, proc: subprocess.Popen) -> None:
    deadline = time.time() + timeout
    while not predicate():
        if proc.poll() is not None:
            pytest.fail(f"the command ended early ({proc.returncode}): {proc.stderr.read()}")
        if time.time() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail("the command did not get far enough in time")
        time.sleep(0.2)


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


# ---- 1. help ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("args, rc", [(["--help"], 0), (["-h"], 0), ([], 2)])
def test_top_level_help_lists_the_commands(args, rc):
    res = lere_cmd(*args)
    assert res.returncode == rc, res.stderr
    assert "Traceback" not in res.stderr
    for command in ("flight-errors", "train", "evaluate", "evolve", "reproduce", "bench"):
        assert command in res.stdout
    assert "95 % CI" in res.stdout  # evaluate's summary line, with its '%', reaches the help intact


@pytest.mark.parametrize("command", ["flight-errors", "train", "evaluate", "evolve", "reproduce", "bench"])
def test_every_command_has_help_with_the_shared_flags(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    shared = ("--out", "--no-progress", "--quiet", "-q", "--verbose", "-v")
    for flag in shared if command == "bench" else ("--config", "--seed", *shared):
        assert flag in text, (command, flag)


def test_top_level_summaries_are_whole_sentences():
    res = lere_cmd("--help")
    text = " ".join(res.stdout.split())
    assert "Evolve hybrid rewards with LERE or the EUREKA baseline; prints R_opt and where its trained policy is." in text


# ---- 2. Ctrl-C ---------------------------------------------------------------------------------------
def test_ctrl_c_in_train_is_one_line_exit_130_and_resumable(tmp_path):
    out = tmp_path / "run"
    proc = popen("train", "--preset", "smoke", "--episodes", "100000", "--out", str(out), "--no-progress",
                 cwd=tmp_path)
    wait_for(lambda: (out / "run.json").is_file()
             and json.loads((out / "run.json").read_text()).get("episodes_done", 0) >= 1, 300, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted"
    assert f"the checkpoint holds {meta['episodes_done']} episode(s)" in err
    assert f"resume with `lere train --resume {out}`" in err
    res = lere_cmd("train", "--resume", str(out), "--episodes", str(meta["episodes_done"] + 1), "--no-progress",
                   timeout=300)
    assert res.returncode == 0, res.stderr
    assert json.loads((out / "run.json").read_text())["status"] == "complete"


def test_ctrl_c_in_evolve_stops_the_workers_quietly_and_marks_the_run_interrupted(tmp_path):
    out = tmp_path / "evo"
    proc = popen("evolve", "--preset", "smoke", "--out", str(out), "--no-progress", "--workers", "2",
                 "--train-episodes", "1000", cwd=tmp_path)
    # interrupt while candidates train in worker processes
    wait_for(lambda: any((out / "rounds" / "r0").glob("c*/job/train/run.json")), 480, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == (f"lere evolve: interrupted; finished steps are kept: resume with "
                                            f"`lere evolve --resume {out}`")
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"
    deadline = time.time() + 20
    while group_alive(proc.pid) and time.time() < deadline:  # the workers were terminated with the parent
        time.sleep(0.2)
    assert not group_alive(proc.pid)


# ---- 3. a dead LLM endpoint --------------------------------------------------------------------------
def test_evolve_with_a_dead_endpoint_fails_with_exit_1(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        url = f"http://127.0.0.1:{s.getsockname()[1]}/v1"
    cfg = tmp_path / "c.toml"
    cfg.write_text("[evolution]\nmax_retries = 1\nretry_backoff = 0.0\n")
    out = tmp_path / "evo"
    res = lere_cmd("evolve", "--method", "eureka", "--preset", "smoke", "--base-url", url, "--config", str(cfg),
                   "--out", str(out), "--no-progress", timeout=300)
    assert res.returncode == 1, res.stderr
    assert "EUREKA evolution (openai): failed" in res.stdout and "queries 0," in res.stdout
    assert "lere evolve: failed: the designer's endpoint never answered in round 0" in res.stderr
    assert "APIConnectionError" in res.stderr and f"`lere evolve --resume {out}`" in res.stderr
    assert json.loads((out / "run.json").read_text())["status"] == "failed"


# ---- 4. overwrites ------------------------------------------------------------------------------------
def test_evaluate_refuses_an_earlier_evaluation_unless_force(tmp_path, capsys):
    out = tmp_path / "ev"
    base = ["evaluate", "--policy", "hover", "--episodes", "1", "--realizations", "8", "--antennas", "2",
            "--no-progress", "--out", str(out)]
    assert main([*base, "--motion", "fm"]) == 0
    assert f"results: {out / 'results_N2.json'}" in capsys.readouterr().out
    assert main([*base, "--motion", "im"]) == 2
    assert "already holds an evaluation (results_N2.json and 1 more)" in capsys.readouterr().err
    assert main(["evaluate", "--policy", "random", *base[3:], "--motion", "fm"]) == 2  # another policy too
    assert json.loads((out / "results_N2.json").read_text())["policy"] == "hover"
    assert main([*base, "--motion", "im", "--force"]) == 0
    assert set(json.loads((out / "results_N2.json").read_text())["results"]) == {"im"}
    assert not (out / "trajectory_fm_N2.png").exists()  # no plot outlives its results
    assert (out / "trajectory_im_N2.png").is_file()


def test_flight_errors_refuses_an_earlier_study_and_a_run_directory(tmp_path, capsys):
    study = tmp_path / "fe"
    study.mkdir()
    (study / "summary.txt").write_text("an earlier study\n")
    assert main(["flight-errors", "--preset", "smoke", "--out", str(study), "--no-progress"]) == 2
    assert "already holds files; the study would overwrite them" in capsys.readouterr().err
    assert (study / "summary.txt").read_text() == "an earlier study\n"
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text("{}")
    assert main(["flight-errors", "--preset", "smoke", "--out", str(run), "--force"]) == 2
    assert "holds a training or evolution run" in capsys.readouterr().err


# ---- 5. a reward that hangs after screening ---------------------------------------------------------------
def test_a_reward_that_hangs_in_training_fails_the_run_naming_the_reward(tmp_path, monkeypatch, capsys):
    from lere.rewards import hybrid

    monkeypatch.setattr(hybrid, "STEP_TIME_LIMIT_S", 0.5)
    reward = tmp_path / "hang.py"
    reward.write_text(HANG_AFTER_20_CALLS)
    out = tmp_path / "run"
    started = time.time()
    assert main(["train", "--reward-file", str(reward), "--preset", "smoke", "--out", str(out),
                 "--no-progress"]) == 2
    assert time.time() - started < 120
    err = capsys.readouterr().err
    assert "reward 'hang' at slot t=" in err and "did not return within 0.5 s per step and was stopped" in err
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and "reward 'hang'" in meta["error"]


# ---- 6. --resume with --seed -----------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["train", "evolve"])
def test_resume_rejects_a_seed(command, tmp_path, capsys):
    assert main([command, "--resume", str(tmp_path), "--seed", "5"]) == 2
    assert "drop --seed" in capsys.readouterr().err


# ---- 7. consistent flags ---------------------------------------------------------------------------------
def test_version_and_python_dash_m():
    res = lere_cmd("--version")
    assert res.returncode == 0 and res.stdout.strip() == f"lere {lere.__version__}"


@pytest.mark.parametrize("command", ["flight-errors", "train", "evaluate", "evolve", "reproduce", "bench"])
def test_quiet_is_no_progress_everywhere(command):
    from lere.cli import build_parser

    for flag in ("--quiet", "-q", "--no-progress"):
        args = build_parser(command).parse_args([command, *(["flight"] if command == "bench" else []), flag,
                                                 "--out", "x"])
        assert args.no_progress is True


def test_an_unknown_flag_gets_the_commands_usage_and_bench_takes_no_seed():
    res = lere_cmd("train", "--bogus-flag")
    assert res.returncode == 2 and "usage: lere train" in res.stderr
    assert "unrecognized arguments: --bogus-flag" in res.stderr
    res = lere_cmd("bench", "flight", "--seed", "3")
    assert res.returncode == 2 and "usage: lere bench" in res.stderr and "--seed" in res.stderr


def test_verbose_shows_lere_info_logs(monkeypatch, capsys):
    import logging

    from lere.cli import bench

    def run(args):
        logging.getLogger("lere.test").info("an info line")
        return 0

    monkeypatch.setattr(bench, "run", run)
    log = logging.getLogger("lere")
    handlers, level = list(log.handlers), log.level
    try:
        assert main(["bench", "flight"]) == 0
        assert "an info line" not in capsys.readouterr().err
        assert main(["bench", "flight", "-v"]) == 0
        assert "INFO lere.test: an info line" in capsys.readouterr().err
    finally:
        log.handlers[:], log.level = handlers, level


# ---- 8. messages in command-line words --------------------------------------------------------------------
def test_messages_name_flags_not_api_arguments(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "run.json").write_text("{}")
    assert main(["train", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "add --force to replace it" in err and f"`lere train --resume {out}`" in err and "force=True" not in err
    assert main(["train", "--threads", "0", "--out", str(tmp_path / "t")]) == 2
    assert "--threads must be >= 1, got 0" in capsys.readouterr().err
    assert main(["train", "--device", "tpu", "--out", str(tmp_path / "t")]) == 2
    assert "--device must be cpu, cuda or cuda:INDEX, got 'tpu'" in capsys.readouterr().err
    evo = tmp_path / "evo"
    evo.mkdir()
    (evo / "run.json").write_text('{"format": "lere-evolution-run-v1"}')
    assert main(["evolve", "--out", str(evo)]) == 2
    err = capsys.readouterr().err
    assert f"`lere evolve --resume {evo}`" in err and "resume=True" not in err
    assert main(["evolve", "--out", str(out)]) == 2  # a training run's folder
    assert "holds another kind of run" in capsys.readouterr().err


def test_unbounded_range_is_written_open():
    from lere.config import ConfigError, RadioParams

    with pytest.raises(ConfigError, match=r"must be finite; allowed range \(0\.0, inf\)$"):
        RadioParams(max_power=float("inf"))


# ---- 9. reward-file errors ---------------------------------------------------------------------------------
@pytest.mark.parametrize("kind, message", [
    ("empty", "is empty; it must define WEIGHTS"),
    ("directory", "is a directory; give a reward code file"),
    ("binary", "is not UTF-8 text (byte 0)"),
    ("one_line", "reward rejected at stage 'weights'"),
])
def test_reward_file_errors_name_the_file(kind, message, tmp_path, capsys):
    path = tmp_path / "r.py"
    if kind == "directory":
        path.mkdir()
    elif kind == "binary":
        path.write_bytes(b"\xff\xfe\x00binary")
    else:
        path.write_text({"empty": "  \n", "one_line": "x = 1"}[kind])
    assert main(["train", "--reward-file", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"--reward-file {str(path)!r}" in err and message in err
    assert not (tmp_path / "o").exists()


# ---- 10. file permissions ---------------------------------------------------------------------------------
def test_atomic_writes_honour_the_umask(tmp_path):
    from lere.io import atomic_write_text

    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
        os.umask(0o077)
        atomic_write_text(tmp_path / "b.txt", "y")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "b.txt").stat().st_mode) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]  # no temp file left


# ---- 11. smaller items --------------------------------------------------------------------------------------
def test_help_states_defaults(capsys):
    for command, expected in (("evolve", "(default: evolution.method, lere)"),
                              ("reproduce", "quick (the default; its committed run, docs/results/quick, took"),
                              ("evaluate", "(default RUN/eval; required with --policy)"),
                              ("evaluate", "kmeans-ppa, lloyd-ppa, random, hover"),
                              ("flight-errors", "--out DIR")):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert expected in text, command
        if command == "reproduce":  # the time the help quotes is the committed run's
            took = re.search(r"docs/results/quick, took (\d+ min \d+ s) wall", text).group(1)
            readme = Path(__file__).resolve().parents[1] / "docs" / "results" / "quick" / "README.md"
            assert took in " ".join(readme.read_text().split()), took


def test_few_episode_interval_is_clipped_at_zero():
    import numpy as np

    from lere.marl.evaluation import EvalResult, t_interval

    s_ep, per_ep = np.array([0.2, 3.0]), np.array([0.01, 0.3])
    assert t_interval(s_ep)[0] < 0.0 and t_interval(per_ep)[0] < 0.0  # what two episodes give unclipped
    res = EvalResult("p", "im", (0, 1), s_ep, per_ep, np.zeros(2), ({}, {})).summary()
    assert res["S_ep_ci95"] == [0.0, t_interval(s_ep)[1]] and res["PER_ep_ci95"][0] == 0.0


def test_one_episode_is_singular_and_evaluate_says_where_it_wrote(tmp_path, capsys):
    assert main(["evaluate", "--policy", "random", "--episodes", "1", "--realizations", "8", "--antennas", "2",
                 "--motion", "im", "--no-progress", "--out", str(tmp_path / "one")]) == 0
    text = capsys.readouterr().out
    assert "(1 episode, N = 2)" in text and "n/a (one episode)" in text
    assert not any(line.startswith("{") for line in text.splitlines())  # the JSON is in results_N2.json
    assert f"results: {tmp_path / 'one' / 'results_N2.json'} and trajectory plots in {tmp_path / 'one'}" in text


# ---- 12. --device -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["evaluate", "evolve"])
def test_device_flag_is_checked(command, tmp_path, capsys):
    extra = ["--policy", "hover"] if command == "evaluate" else []
    assert main([command, *extra, "--device", "cuda:x", "--out", str(tmp_path / "o")]) == 2
    assert "--device must be cpu, cuda or cuda:INDEX" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_missing_tensorboard_is_said_when_someone_watches(tmp_path, caplog):
    import importlib.util
    import logging

    from lere.config import LereConfig
    from lere.marl import apply_preset, train

    if importlib.util.find_spec("tensorboard") is not None:
        pytest.skip("tensorboard is installed here")
    config = apply_preset(LereConfig(), "smoke")
    with caplog.at_level(logging.INFO, logger="lere.marl"):
        train(config, "lere_opt", episodes=1, out=tmp_path / "quiet", progress=False)
        assert [r.levelno for r in caplog.records if "tensorboard is not installed" in r.message] == [logging.INFO]
        caplog.clear()
        train(config, "lere_opt", episodes=1, out=tmp_path / "watched", progress=True)
    assert [r.levelno for r in caplog.records if "tensorboard is not installed" in r.message] == [logging.WARNING]


def test_bench_announces_each_benchmark_and_keeps_its_output(tmp_path, monkeypatch, capsys):
    folder = tmp_path / "benchmarks"
    folder.mkdir()
    for name in ("flight", "radio", "env", "marl"):
        (folder / f"bench_{name}.py").write_text(f"import sys\nprint('timing of {name}', sys.argv[1:])\n")
    monkeypatch.chdir(tmp_path)  # a source checkout's benchmarks/ is looked up from the working folder first
    assert main(["bench", "all", "--quick", "--out", str(tmp_path / "res")]) == 0
    captured = capsys.readouterr()
    assert "[1/4] bench flight:" in captured.err and "[4/4] bench marl:" in captured.err
    assert "timing of radio ['--quick']" in captured.out
    assert (tmp_path / "res" / "bench_env.txt").read_text() == "timing of env ['--quick']\n"
    assert main(["bench", "flight", "--no-progress"]) == 0
    assert "bench flight" not in capsys.readouterr().err


# ---- 13. messages name the flag, input is checked before any work, bugs are not bad input -----------------
@pytest.mark.parametrize("argv, message", [
    (["evaluate", "--policy", "random", "--antennas", "0"], "--antennas 0 is outside the allowed range [1, 256]"),
    (["evaluate", "--policy", "random", "--realizations", "0"], "--realizations 0 is outside the allowed range [1, "),
    (["evolve", "--workers", "0"], "--workers 0 is outside the allowed range [1, "),
    (["evolve", "--method", "eureka", "--candidates", "0"], "--candidates 0 is outside the allowed range [1, "),
    (["train", "--layout-seed", "-5"], "--layout-seed -5 is outside the allowed range [0, "),
    (["train", "--num-envs", "0"], "--num-envs must be >= 1, got 0"),
    (["reproduce", "--workers", "0"], "--workers must be >= 1, got 0"),
    (["reproduce", "--layout-seeds", "1", "1"], "--layout-seeds must be distinct and >= 0, got 1 1"),
])
def test_range_errors_name_the_flag_before_any_work(argv, message, tmp_path, capsys):
    out = tmp_path / "o"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Params" not in err and "Config." not in err, err
    assert not out.exists()  # refused before any work: no folder, no progress bar
    assert "%|" not in err


def test_an_unknown_experiment_is_refused_by_name(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--only", "nosuch", "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    assert "argument --only: invalid choice: 'nosuch'" in capsys.readouterr().err


def test_a_toml_error_names_the_file_and_its_key(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[scenario.radio]\nn_antennas = 0\n")
    assert main(["train", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"config file {str(cfg)!r}: [scenario.radio] n_antennas = 0 is outside the allowed range [1, 256]" in err
    cfg.write_text("[scenario]\nlayout_seed = -5\n")  # a flag that sets the same field does not take the blame
    assert main(["train", "--config", str(cfg), "--layout-seed", "3", "--out", str(tmp_path / "o")]) == 2
    assert "[scenario] layout_seed = -5" in capsys.readouterr().err


def test_a_bug_exits_1_with_the_traceback_not_as_bad_input(monkeypatch, capsys):
    from lere.cli import bench

    def broken(args):
        raise ValueError("an internal inconsistency")

    monkeypatch.setattr(bench, "run", broken)
    assert main(["bench", "flight"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "ValueError: an internal inconsistency" in err
    assert "this is a bug, please report it" in err


def test_a_folder_holding_another_reproduction_is_bad_input_not_a_bug(tmp_path, capsys):
    # the user named the folder (lere.io.FolderInUse, raised before any work): exit 2 with one line, no traceback
    (tmp_path / "reproduce.json").write_text(json.dumps({"preset": "quick"}))
    assert main(["reproduce", "--preset", "smoke", "--only", "flight_errors", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "holds a reproduction with another preset" in err and "Traceback" not in err


def test_resume_of_a_complete_run_says_so(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"status": "complete", "episodes_done": 3, "motion": "fm", "seed": 0}))
    assert main(["train", "--resume", str(run)]) == 0
    out = capsys.readouterr().out
    assert f"{run} is already complete (3 episodes); nothing to do" in out
    assert f"`lere train --resume {run} --episodes N` (N > 3)" in out


def test_train_ends_with_a_short_summary():
    from types import SimpleNamespace

    from lere.cli.train import _summary

    result = SimpleNamespace(reward_name="lere_opt", motion="fm", seed=2, stopped_early=False, env_steps=120,
                             wall_time=75.4, history=[{"S_ep": 4.1234, "PER_ep": 0.1}],
                             evaluations=[{"episode": 3, "S_ep_mean": 4.5, "S_ep_ci95": [4.0, 5.0], "PER_ep_mean": 0.09}],
                             run_dir=Path("runs/x"))
    text = _summary(result)
    assert text.splitlines()[0] == "train lere_opt (FM), seed 2: complete, 1 episodes (120 env steps), 1 min 15 s wall " \
                                   "in this call"
    assert "test seeds at episode 3: S_ep 4.500 [4.000, 5.000] bit/s/Hz, PER_ep 0.0900" in text
    assert "run: runs/x (run.json" in text and len(text.splitlines()) == 4


def test_command_side_names_match_the_library():
    from lere.baselines import POLICIES
    from lere.cli.evaluate import BASELINES
    from lere.cli.reproduce import EXPERIMENTS as NAMES
    from lere.experiments.reproduce import EXPERIMENTS

    assert BASELINES == tuple(POLICIES) and NAMES == tuple(EXPERIMENTS)


def test_importing_the_plot_style_leaves_the_backend_alone():
    code = ("import matplotlib; matplotlib.use('svg'); import lere.experiments.style, lere.marl.plots; "
            "print(matplotlib.get_backend())")
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**env, "PYTHONPATH": SRC},
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "svg"


# ---- 14. progress in a log --------------------------------------------------------------------------------
def test_a_bar_in_a_log_writes_whole_lines():
    import io

    from lere.progress import LineBar, progress_bar

    log = io.StringIO()
    bar = progress_bar(total=3, desc="jobs", file=log, mininterval=0)
    assert isinstance(bar, LineBar)
    for _ in range(3):
        bar.update()
    bar.write("a message", file=log)
    bar.close()
    text = log.getvalue()
    assert "\r" not in text and "\n\n" not in text
    lines = text.splitlines()
    assert lines[0].startswith("jobs:   0%") and "a message" in lines and lines[-1].startswith("jobs: 100%")


def test_the_job_bar_is_told_its_total(tmp_path):
    from lere.jobs import run_jobs

    told = []
    assert run_jobs([], on_todo=told.append) == [] and told == [0]


def test_the_training_bar_leaves_the_compile_and_the_warm_up_out_of_its_rate(monkeypatch, capsys):
    from lere import progress

    monkeypatch.setattr(progress, "kernels_to_compile", lambda: True)
    bar = progress.TrainingBar(3, 0, "train r (fm)", enabled=True, warm=False)
    assert "compiling kernels (first run only" in capsys.readouterr().err
    assert "no ETA" in str(bar.bar)
    bar.update(1, learning=False, S_ep="1.00")
    assert bar.bar.initial == 1  # the bar's clock starts after the compiling episode
    assert "no ETA" in str(bar.bar)
    bar.update(1, learning=True, S_ep="1.00")
    assert bar.bar.bar_format is None and "no ETA" not in str(bar.bar)
    bar.update(1, learning=True, S_ep="1.00")
    bar.close()
    assert capsys.readouterr().err.splitlines()[-1].startswith("train r (fm): 100%")


def test_a_training_bar_without_output_takes_its_updates():
    from lere.progress import TrainingBar

    bar = TrainingBar(2, 0, "train r (fm)", enabled=False, warm=False)
    bar.update(1, learning=False, S_ep="1.00")
    bar.update(1, learning=True, S_ep="1.00")
    bar.close()
