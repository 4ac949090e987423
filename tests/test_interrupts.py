"""A Ctrl-C that lands inside a compiled call reaches Python as a SystemError caused by the KeyboardInterrupt; runs
treat it as the interrupt it is (run marked interrupted and resumable, exit 130), and nothing else as one."""

import dataclasses
import json

import pytest

from lere.cli import EXIT_INTERRUPTED, main
from lere.config import LereConfig
from lere.interrupts import caused_by_ctrl_c
from lere.marl import apply_preset, train


def wrapped_interrupt() -> SystemError:
    """What CPython raises when SIGINT is handled inside a numba dispatcher call."""
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as inner:
            raise SystemError("CPUDispatcher(<function f>) returned a result with an exception set") from inner
    except SystemError as exc:
        return exc


def test_the_chain_is_read_through_cause_and_context():
    assert caused_by_ctrl_c(KeyboardInterrupt())
    assert caused_by_ctrl_c(wrapped_interrupt())
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise RuntimeError("during handling")        # implicit context, no cause
    except RuntimeError as exc:
        assert caused_by_ctrl_c(exc)
    assert not caused_by_ctrl_c(SystemError("a real one"))
    assert not caused_by_ctrl_c(ValueError("bad"))
    loop = ValueError("a")
    other = ValueError("b")
    loop.__context__, other.__context__ = other, loop     # a cyclic chain ends
    assert not caused_by_ctrl_c(loop)


def smoke_config():
    cfg = apply_preset(LereConfig(), "smoke")
    return dataclasses.replace(cfg, maddpg=dataclasses.replace(cfg.maddpg, checkpoint_every=1))


def test_a_wrapped_ctrl_c_marks_the_run_interrupted_and_it_resumes(tmp_path, faulty_reward):
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):   # 10 slots per episode: lands in episode 2
        train(smoke_config(), faulty_reward(14, wrapped_interrupt), motion="im", episodes=3, seed=0, out=out,
              progress=False)
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted" and meta["episodes_done"] == 1 and "error" not in meta
    resumed = train(None, "lere_opt", motion="im", seed=0, out=out, resume=True, progress=False)
    assert [r["episode"] for r in resumed.history] == [1, 2, 3]


def test_a_real_failure_still_fails_the_run(tmp_path, faulty_reward):
    out = tmp_path / "run"
    with pytest.raises(SystemError):
        train(smoke_config(), faulty_reward(0, lambda: SystemError("not an interrupt")), motion="im", episodes=1,
              seed=0, out=out, progress=False)
    assert json.loads((out / "run.json").read_text())["status"] == "failed"


def test_the_cli_exits_130_on_a_wrapped_ctrl_c(monkeypatch, capsys, tmp_path):
    import lere.marl.assess

    def interrupted(*args, **kwargs):
        raise wrapped_interrupt()

    monkeypatch.setattr(lere.marl.assess, "assess", interrupted)
    assert main(["evaluate", "--policy", "hover", "--episodes", "1", "--out", str(tmp_path / "e"),
                 "--no-progress"]) == EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert err.strip() == "lere evaluate: interrupted"
