"""The reward sandbox (docs/design.md "Reward sandbox") against the hostile corpus in tests/hostile_rewards/.

Every file there is a reward that otherwise looks valid; its second line states the outcome:
``rejected STAGE [LINE]: FRAGMENT`` (load_reward refuses it), ``fails STAGE: FRAGMENT`` (it loads, then an
evaluation fails naming the reward; a worker that overran or hoarded memory is replaced) or ``runs``. After
each one the host is unchanged: numpy's and math's attributes, a radio SE result and a logged episode.
"""

from __future__ import annotations

import math
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from lere.record import EpisodeRecord
from lere.rewards import (
    NAMED_REWARDS,
    HybridReward,
    RewardEvaluationError,
    RewardRejected,
    SandboxedReward,
    get_reward,
    hybrid,
    load_reward,
    synthetic_records,
)

CORPUS_DIR = Path(__file__).parent / "hostile_rewards"
CORPUS = sorted(CORPUS_DIR.glob("*.py"))
_EXPECT = re.compile(r"^# expect: (?:(rejected|fails) (\w+)(?: (\d+))?: (.+)|(runs))$")
MEMORY_MB = 256
CATEGORIES = ("module patching", "loops in finally", "finally: return", "C-level overrun", "memory hoarded",
              "sandbox-aware", "record mutation", "huge numbers", "bigints", "duplicate keys")


def _expectation(path: Path) -> tuple[str, str | None, int | None, str | None]:
    lines = path.read_text(encoding="utf-8").splitlines()
    match = _EXPECT.match(lines[1])
    assert match, f"{path.name}: the second line must state the outcome ('# expect: ...')"
    if match.group(5):
        return "runs", None, None, None
    return match.group(1), match.group(2), int(match.group(3)) if match.group(3) else None, match.group(4)


def _public(module) -> dict:
    out = {}
    for name in dir(module):
        if not name.startswith("_"):
            try:
                out[name] = getattr(module, name)
            except AttributeError:  # deprecated aliases raise on access
                continue
    return out


def _radio_se() -> np.ndarray:
    from lere.config import RadioParams, ScenarioConfig
    from lere.radio import channel_statistics, downlink_terms

    cfg = ScenarioConfig(n_uavs=4, n_ues=10, radio=RadioParams(n_antennas=6, realizations=20))
    rng = np.random.default_rng(0)
    uav = rng.uniform(cfg.region_low, cfg.region_high, (4, 3))
    ue = rng.uniform(0.0, 1000.0, (10, 2))
    stats = channel_statistics(uav, ue, cfg.radio, 20, np.random.default_rng(1), area=tuple(cfg.area_size))
    return downlink_terms(stats, np.full((4, 10), 0.1)).se


@pytest.fixture(scope="module")
def host():
    """What no reward may change: numpy's and math's attributes, a radio result, a logged episode."""
    episode = EpisodeRecord.from_steps(synthetic_records(6, seed=11))
    return {"numpy": _public(np), "math": _public(math), "typecodes": dict(np.typecodes), "se": _radio_se(),
            "episode": episode, "episode_copy": {k: v.copy() for k, v in episode.arrays.items()}}


def _assert_host_unchanged(host) -> None:
    now = _public(np)
    assert now.keys() == host["numpy"].keys()
    changed = [name for name, value in host["numpy"].items() if now[name] is not value]
    assert not changed, f"numpy attributes changed: {changed[:5]}"
    assert all(getattr(math, k) is v for k, v in host["math"].items())
    assert dict(np.typecodes) == host["typecodes"]
    np.testing.assert_array_equal(_radio_se(), host["se"])
    for name, value in host["episode_copy"].items():
        np.testing.assert_array_equal(host["episode"].arrays[name], value, err_msg=name)


def test_corpus_covers_every_category() -> None:
    text = " ".join(p.read_text(encoding="utf-8").splitlines()[0] for p in CORPUS)
    missing = [c for c in CATEGORIES if f"category: {c}" not in text]
    assert not missing


@pytest.mark.parametrize("path", CORPUS, ids=[p.stem for p in CORPUS])
def test_hostile_reward(path: Path, host, monkeypatch) -> None:
    monkeypatch.setattr(hybrid, "STEP_TIME_LIMIT_S", 0.5)
    outcome, stage, line, fragment = _expectation(path)
    code = path.read_text(encoding="utf-8")
    if outcome == "rejected":
        with pytest.raises(RewardRejected) as info:
            load_reward(code, name=path.stem, timeout_s=2.0, memory_mb=MEMORY_MB)
        assert info.value.stage == stage, info.value
        assert line is None or info.value.line == line, info.value
        assert fragment in info.value.reason, info.value
    else:
        reward = load_reward(code, name=path.stem, timeout_s=2.0, memory_mb=MEMORY_MB)
        assert isinstance(reward, SandboxedReward)
        records = synthetic_records(6, seed=12)
        errors = []
        for record in records:
            pid = reward.worker_pid
            try:
                reward.evaluate(record)
            except RewardEvaluationError as exc:
                errors.append((str(exc), pid))
                break
        try:
            reward.score_episode(host["episode"])
        except RewardEvaluationError as exc:
            errors.append((str(exc), None))
        if outcome == "runs":
            assert not errors
        else:
            assert errors, "the hostile reward was never stopped"
            message, pid = errors[0]
            assert f"reward '{path.stem}'" in message and fragment in message, message
            if stage in ("timeout", "memory"):  # replaced: the next call runs in a fresh worker
                assert pid is not None and reward.worker_pid != pid
                reward.evaluate(records[0])
        reward.close()
    _assert_host_unchanged(host)


def test_timeout_is_reported_within_the_limit_plus_the_grace(monkeypatch) -> None:
    import time

    from lere.rewards.sandbox import KILL_GRACE_S

    monkeypatch.setattr(hybrid, "STEP_TIME_LIMIT_S", 0.3)
    reward = load_reward((CORPUS_DIR / "c_level_overrun.py").read_text(encoding="utf-8"), name="overrun")
    started = time.monotonic()
    with pytest.raises(RewardEvaluationError, match="killed"):
        reward.evaluate(synthetic_records(1, seed=1)[0])
    assert time.monotonic() - started < 0.3 + KILL_GRACE_S + 1.0


def test_facade_is_read_only_and_holds_the_real_functions() -> None:
    import types

    from lere.rewards._worker import read_only_modules

    modules = read_only_modules()
    fnp = modules["numpy"]
    assert fnp.log2 is np.log2 and fnp.linalg.norm is np.linalg.norm and modules["math"].sqrt is math.sqrt
    for target, name in ((fnp, "log2"), (fnp.linalg, "norm"), (modules["math"], "sqrt")):
        with pytest.raises(AttributeError, match="read-only"):
            setattr(target, name, None)
        with pytest.raises(AttributeError, match="read-only"):
            delattr(target, name)
    assert isinstance(fnp.typecodes, types.MappingProxyType)
    with pytest.raises(TypeError):
        fnp.typecodes["All"] = "?"
    assert not hasattr(fnp, "ctypeslib") and not hasattr(fnp, "random")  # screened names are not even there
    assert np.log2 is _public(np)["log2"]


@pytest.mark.parametrize("name", sorted(NAMED_REWARDS))
def test_sandboxed_numbers_are_the_in_process_ones_bit_for_bit(name: str) -> None:
    trusted = get_reward(name)
    assert type(trusted) is HybridReward  # the project's own rewards stay in-process
    sandboxed = load_reward(NAMED_REWARDS[name], name=name)
    records = synthetic_records(12, seed=21)
    for record in records:
        a, b = sandboxed.evaluate(record), trusted.evaluate(record)
        assert a.total.tobytes() == b.total.tobytes()
        assert a.global_terms == b.global_terms
        assert {k: np.asarray(v).tobytes() for k, v in a.local_terms.items()} == {
            k: np.asarray(v).tobytes() for k, v in b.local_terms.items()}
    episode = EpisodeRecord.from_steps(records)
    sa, sb = sandboxed.score_episode(episode), trusted.score_episode(episode)
    assert sa.rewards.tobytes() == sb.rewards.tobytes()
    for part in ("global_terms", "local_terms"):
        assert {k: v.tobytes() for k, v in getattr(sa, part).items()} == {
            k: v.tobytes() for k, v in getattr(sb, part).items()}
    sandboxed.close()


def test_records_of_several_episodes_are_scored_in_one_round_trip() -> None:
    from lere.rewards import score_steps

    sandboxed = load_reward(NAMED_REWARDS["lere_r3"], name="lere_r3")
    records = synthetic_records(5, seed=31)
    calls = []
    request = sandboxed._slot[0].request
    sandboxed._slot[0].request = lambda *a: calls.append(a[0]) or request(*a)
    scored = score_steps(sandboxed, records)
    assert calls == [b"P"]
    for record, (rewards, breakdown) in zip(records, scored):
        assert rewards.tobytes() == get_reward("lere_r3").evaluate(record).total.tobytes()
        assert breakdown.global_terms == get_reward("lere_r3").evaluate(record).global_terms
    sandboxed.close()


def test_env_rewards_are_identical_with_a_sandboxed_reward() -> None:
    from lere.config import ScenarioConfig
    from lere.env import UavCellFreeEnv

    cfg = ScenarioConfig(n_uavs=4, n_ues=10)
    sandboxed = load_reward(NAMED_REWARDS["lere_opt"], name="lere_opt")
    envs = [UavCellFreeEnv(cfg, motion="im", reward=r) for r in (get_reward("lere_opt"), sandboxed)]
    for env in envs:
        env.reset_arrays(seed=3)
    rng = np.random.default_rng(4)
    for _ in range(5):
        a = rng.uniform(-1, 1, (envs[0].n_agents, envs[0].action_dim))
        r0, r1 = (env.step_arrays(a)[1] for env in envs)
        assert r0.tobytes() == r1.tobytes()
    sandboxed.close()


def test_worker_reports_its_protections_and_pickles_into_a_new_worker() -> None:
    import sys

    reward = load_reward(NAMED_REWARDS["human"], name="human")
    held = reward.protections
    assert set(held) == {"network namespace", "seccomp", "rlimits"}
    if sys.platform == "linux":
        assert "address space 512 MiB" in held["rlimits"] and "no new file or socket" in held["rlimits"]
    back = pickle.loads(pickle.dumps(reward))
    assert isinstance(back, SandboxedReward) and back.worker_pid != reward.worker_pid
    record = synthetic_records(1, seed=5)[0]
    assert back.evaluate(record).total.tobytes() == reward.evaluate(record).total.tobytes()
    back.close()
    reward.close()
    assert reward.worker_pid is None
    assert reward.evaluate(record).total.shape == (4,)  # a closed reward starts a fresh worker
    reward.close()
