"""RLAC (Eq. (RLAC)): the well/poor split, the verdict against closed forms, conservation of the
component shares, logic feedback naming the culprit, and executability screening."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from lere.record import EpisodeRecord
from lere.evolution.feedback import logic_feedback
from lere.evolution.rlac import EpisodeBank, component_contributions, rlac_check, screen_candidate
from lere.rewards import get_reward, load_reward, synthetic_records

T = 12


def reward_code(global_w: dict, local_w: dict) -> str:
    attrs = {"S_dl": "se_mean", "P_F": "per_penalty", "B_L_SE": "local_se_share"}
    g = ", ".join(f"{k!r}: ctx.c.{attrs[k]}" for k in global_w)
    loc = ", ".join(f"{k!r}: ctx.c.{attrs[k]}" for k in local_w)
    return (f"WEIGHTS = {{'global': {global_w!r}, 'local': {local_w!r}}}\n\n"
            f"def global_terms(ctx):\n    return {{{g}}}\n\n\ndef local_terms(ctx):\n    return {{{loc}}}\n")


def make_bank(n: int, per_scale=None, slots: int = T) -> EpisodeBank:
    """Episodes whose SE is scaled so that S_ep (here: the mean S_dl over all slots) is known exactly."""
    base = EpisodeRecord.from_steps(synthetic_records(slots, n_uavs=3, n_ues=5, seed=1))
    episodes = []
    for i in range(n):
        arrays = {k: np.array(v) for k, v in base.arrays.items()}
        factor = 0.5 + i  # episode i has S_ep increasing with i
        arrays["se"] = arrays["se"] * factor
        arrays["se_mean"] = arrays["se_mean"] * factor
        if per_scale is not None:
            arrays["per"] = arrays["per"] * per_scale(i)
        episodes.append(EpisodeRecord(arrays=arrays, meta={"id": f"ep{i}", "S_ep": float(arrays["se_mean"].mean()),
                                                           "PER_ep": float(arrays["per"].mean())}))
    return EpisodeBank(tuple(episodes))


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 30), frac=st.floats(0.01, 0.5))
def test_split_is_disjoint_ordered_and_sized(n, frac):
    s = np.random.default_rng(n).permutation(n).astype(float)
    eps = tuple(EpisodeRecord(arrays={}, meta={"id": str(i), "S_ep": s[i], "PER_ep": 0.0}) for i in range(n))
    well, poor = EpisodeBank(eps).split(frac)
    k = max(1, min(n // 2, int(round(frac * n))))
    assert len(well) == len(poor) == k
    assert set(well).isdisjoint(poor)
    assert min(s[well]) >= max(s[poor])
    assert sorted(s[well], reverse=True) == list(s[well])


def test_se_reward_passes_with_the_closed_form_margin_and_its_negation_fails():
    bank = make_bank(6)
    good = load_reward(reward_code({"S_dl": 1.0}, {}), name="good")
    res = rlac_check(good, bank, 1 / 3)
    s = [ep.meta["S_ep"] for ep in bank.episodes]
    # G(tau | S_dl) = sum_t S_dl[t] = T * S_ep; T_well = episodes 5, 4; T_poor = 0, 1
    assert res.passed and res.well == (5, 4) and res.poor == (0, 1)
    assert res.margin == pytest.approx(T * (s[4] - s[1]))
    assert res.well_worst == 4 and res.poor_best == 1
    bad = load_reward(reward_code({"S_dl": -1.0}, {}), name="bad")
    res = rlac_check(bad, bank, 1 / 3)
    assert not res.passed and res.margin == pytest.approx(-T * (s[5] - s[0]))


def test_component_shares_add_up_to_the_cooperative_return():
    ep = make_bank(2).episodes[1]
    for name in ("lere_opt", "human", "eureka", "lere_r1"):
        reward = get_reward(name)
        total, shares = component_contributions(reward, ep)
        rewards = reward.score_episode(ep).rewards
        assert total == pytest.approx(rewards.sum() / rewards.shape[1])  # Eq. (RLAC): 1/M sum_m sum_t r_m[t]
        assert sum(shares.values()) == pytest.approx(total)
        assert set(shares) == {f"global:{k}" for k in reward.weights["global"]} | {
            f"local:{k}" for k in reward.weights["local"]}


def test_logic_feedback_names_the_component_that_favours_the_poor_episode():
    # poor episodes fly much worse (PER x20) and a reward that *pays* for PER ranks them higher
    bank = make_bank(6, per_scale=lambda i: 20.0 if i < 2 else 1.0)
    reward = load_reward(reward_code({"S_dl": 0.1}, {"P_F": 5.0}), name="pays_per")
    res = rlac_check(reward, bank, 1 / 3)
    assert not res.passed
    fb = logic_feedback("pays_per", res, bank)
    assert fb["culprits"][0] == "local:P_F" and "FAILED" in fb["text"] and "local:P_F" in fb["text"]
    assert fb["components"][0]["poor_minus_well"] > 0
    fixed = load_reward(reward_code({"S_dl": 0.1}, {"P_F": -5.0}), name="fixed")
    assert rlac_check(fixed, bank, 1 / 3).passed


def test_screening_stages():
    bank = make_bank(4, slots=30)
    ok = screen_candidate(reward_code({"S_dl": 1.0}, {"B_L_SE": 0.5}), "ok", bank, 0.25)
    assert ok.executable and ok.passed and ok.rlac is not None
    bad_import = screen_candidate("import os\n" + reward_code({"S_dl": 1.0}, {}), "imp", bank, 0.25)
    assert not bad_import.executable and bad_import.stage == "static" and bad_import.line == 1
    # runs on the loader's check records (t < 8) but breaks on a long logged episode
    late = reward_code({"S_dl": 1.0}, {}).replace(
        "def global_terms(ctx):\n", "def global_terms(ctx):\n    if ctx.t >= 20:\n        raise ValueError('late')\n")
    res = screen_candidate(late, "late", bank, 0.25)
    assert not res.executable and res.stage == "bank" and "late" in res.reason
    eureka = screen_candidate(reward_code({"S_dl": -1.0}, {}), "e", None, 0.25, run_rlac=False)
    assert eureka.passed and eureka.rlac is None
    with pytest.raises(ValueError, match="bank"):
        screen_candidate(reward_code({"S_dl": 1.0}, {}), "x", None, 0.25)


def test_bank_validation():
    ep = make_bank(2).episodes[0]
    with pytest.raises(ValueError, match="at least 2"):
        EpisodeBank((ep,))
    with pytest.raises(ValueError, match="lacks 'S_ep'"):
        EpisodeBank((ep, EpisodeRecord(arrays=ep.arrays, meta={"id": "x"})))
    with pytest.raises(ValueError, match="well_fraction"):
        make_bank(2).split(0.7)


def test_bank_is_collected_once_per_scenario(tmp_path):
    from lere.config import EvolutionConfig, LereConfig, RadioParams, ScenarioConfig
    from lere.evolution.bank import BANK_POLICIES, collect_bank

    def cfg(n_ues):
        sc = ScenarioConfig(n_uavs=2, n_ues=n_ues, episode_length=3, se_window=1,
                            radio=RadioParams(realizations=4, eval_realizations=4))
        return LereConfig(scenario=sc, evolution=EvolutionConfig(rlac_episodes_per_policy=1))

    bank = collect_bank(cfg(4), tmp_path)
    assert len(bank.episodes) == len(BANK_POLICIES)
    assert [ep.meta["id"] for ep in bank.episodes][:3] == ["random-0", "hover-0", "kmeans-ppa-0"]
    stamp = (tmp_path / "hover-0.npz").stat().st_mtime_ns
    again = collect_bank(cfg(4), tmp_path)                   # same scenario: reloaded, not collected
    assert (tmp_path / "hover-0.npz").stat().st_mtime_ns == stamp
    assert np.array_equal(again.episodes[1].arrays["se"], bank.episodes[1].arrays["se"])
    other = collect_bank(cfg(5), tmp_path)                   # another scenario: collected anew
    assert other.episodes[1].arrays["se"].shape == (3, 5)
    # noisy K-means-PPA differs from K-means-PPA on the same layout; hover keeps the UAVs' targets
    by = {ep.meta["id"]: ep for ep in other.episodes}
    assert not np.array_equal(by["kmeans-ppa-0"].arrays["q_tgt"], by["kmeans-ppa+noise-0"].arrays["q_tgt"])
    assert np.array_equal(by["kmeans-ppa-0"].arrays["ue_pos"], by["kmeans-ppa+noise-0"].arrays["ue_pos"])


def test_batched_bank_equals_episodes_run_one_by_one(tmp_path):
    """collect_bank steps its episodes side by side; each equals the policy's lone episode on one env."""
    from lere.baselines import make_policy
    from lere.config import EvolutionConfig, LereConfig, RadioParams, ScenarioConfig
    from lere.env import UavCellFreeEnv
    from lere.evolution.bank import _SEED_BASE, NoisyPolicy, collect_bank
    from lere.marl.rollout import run_policy_episode

    sc = ScenarioConfig(n_uavs=2, n_ues=4, episode_length=3, se_window=1,
                        radio=RadioParams(realizations=4, eval_realizations=4))
    config = LereConfig(scenario=sc, evolution=EvolutionConfig(rlac_episodes_per_policy=2))
    bank = collect_bank(config, tmp_path, seed=3)
    env = UavCellFreeEnv(sc, motion=config.evolution.motion, keep_records=True)
    for ep in bank.episodes:
        policy = make_policy(ep.meta["policy"], seed=3)
        if ep.meta["noisy"]:
            policy = NoisyPolicy(policy, config.evolution.rlac_noise_std, seed=4)
        run_policy_episode(env, policy, _SEED_BASE + 3 * 1_000 + ep.meta["episode"])
        lone = env.episode_record()
        assert set(lone.arrays) == set(ep.arrays)
        for name, arr in lone.arrays.items():
            np.testing.assert_array_equal(ep.arrays[name], arr, err_msg=f"{ep.meta['id']}: {name}")
