"""Conformance of every adapter: Gymnasium, PettingZoo, SB3, rsl-rl (parametrized over backends)."""

from __future__ import annotations

import pickle

import gymnasium
import numpy as np
from gymnasium.utils.env_checker import check_env as gym_check_env
from gymnasium.vector import AutoresetMode

import crona
from crona.gym import SCENES, CronaEnv


def test_registered_ids() -> None:
    for scene in SCENES:
        assert f"crona/{scene}-v0" in gymnasium.registry
        assert f"crona/{scene}-single-v0" in gymnasium.registry
    assert set(s.lower() for s in SCENES) == set(crona.SCENES)


def test_gymnasium_check_env_single_agent(backend: str) -> None:
    env = gymnasium.make("crona/Ranch-single-v0", backend=backend, horizon=40).unwrapped
    assert isinstance(env, CronaEnv)
    gym_check_env(env, skip_render_check=True)
    assert isinstance(env.action_space, gymnasium.spaces.Discrete)
    assert set(env.observation_space.spaces) == {"pose", "depth", "audio", "instruction"}


def test_gymnasium_check_env_team(backend: str) -> None:
    env = gymnasium.make("crona/Studio-v0", backend=backend, horizon=30).unwrapped
    gym_check_env(env, skip_render_check=True)


def test_single_agent_episode_flags_are_python_bools(backend: str) -> None:
    env = CronaEnv("studio", "single", backend=backend, horizon=5)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert isinstance(info["instruction"], str) and info["instruction"]
    prev = obs
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(crona.TURN_LEFT)
        assert type(terminated) is bool and type(truncated) is bool and type(reward) is float
        assert not np.shares_memory(obs["depth"], prev["depth"])
        prev = obs
    assert truncated and "metrics" in info and info["metrics"]["timeout"] == 1.0
    assert obs["pose"][3] == 5.0  # the episode's last observation
    obs, _ = env.reset()
    assert obs["pose"][3] == 0.0


def test_make_vec_same_step(backend: str) -> None:
    env = crona.make_vec("studio", 3, team="vla", backend=backend, seed=2, horizon=4)
    assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    via_gym = gymnasium.make_vec("crona/Studio-v0", num_envs=3, team="vla", backend=backend, seed=2, horizon=4)
    assert via_gym.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    obs, info = env.reset(seed=9)
    obs2, _ = via_gym.reset(seed=9)
    for k in obs:
        np.testing.assert_array_equal(obs[k], obs2[k])
    assert env.observation_space.contains(obs)
    actions = np.full((3, 2), crona.TURN_RIGHT)
    for _ in range(4):
        obs, reward, term, trunc, info = env.step(actions)
    assert trunc.all() and info["_final_obs"].all()
    np.testing.assert_array_equal(info["final_obs"]["pose"][..., 3], 4.0)
    np.testing.assert_array_equal(obs["pose"][..., 3], 0.0)
    assert (info["final_info"]["metrics"]["timeout"] == 1.0).all()
    env.close()


def test_make_vec_next_step(backend: str) -> None:
    env = crona.make_vec("studio", 2, team="vla", backend=backend, seed=2, horizon=3, autoreset_mode="next_step")
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, _ = env.reset(seed=1)
    a = np.full((2, 2), crona.TURN_LEFT)
    for _ in range(3):
        obs, reward, term, trunc, info = env.step(a)
    # The episode ended: this step shows its last observation.
    assert trunc.all()
    np.testing.assert_array_equal(obs["pose"][..., 3], 3.0)
    # The next step ignores the actions and shows the new episode's first observation, reward 0.
    obs, reward, term, trunc, info = env.step(np.full((2, 2), crona.MOVE_FORWARD))
    np.testing.assert_array_equal(obs["pose"][..., 3], 0.0)
    assert (reward == 0).all() and not term.any() and not trunc.any()
    obs, reward, term, trunc, info = env.step(a)
    np.testing.assert_array_equal(obs["pose"][..., 3], 1.0)


def test_next_step_holds_only_the_envs_that_ended(backend: str) -> None:
    env = crona.make_vec("studio", 2, team="vla", backend=backend, seed=2, horizon=3, autoreset_mode="next_step")
    env.reset(seed=1)
    stop, left = crona.STOP, crona.TURN_LEFT
    # Env 0's agents both stop: its episode ends now, env 1's goes on.
    obs, reward, term, trunc, info = env.step(np.array([[stop, stop], [left, left]]))
    assert term.tolist() == [True, False] and info["_final_info"].tolist() == [True, False]
    np.testing.assert_array_equal(obs["pose"][:, :, 3], [[1, 1], [1, 1]])
    # Env 0 stands still on its next episode's first observation; env 1 steps.
    obs, reward, term, trunc, info = env.step(np.full((2, 2), left))
    np.testing.assert_array_equal(obs["pose"][:, :, 3], [[0, 0], [2, 2]])
    assert reward[0] == 0 and not term.any() and not trunc.any()
    obs, reward, term, trunc, info = env.step(np.full((2, 2), left))
    assert trunc.tolist() == [False, True]
    np.testing.assert_array_equal(obs["pose"][:, :, 3], [[1, 1], [3, 3]])
    env.close()


def test_single_agent_vector_squeezes_the_agent_axis(backend: str) -> None:
    env = gymnasium.make_vec("crona/Ranch-single-v0", num_envs=2, backend=backend)
    obs, _ = env.reset(seed=0)
    assert obs["depth"].shape == (2, 16, 16) and obs["audio"].shape == (2, 2, 65, 26)
    assert isinstance(env.single_action_space, gymnasium.spaces.Discrete)
    obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)


def test_pettingzoo_api_and_seed(backend: str) -> None:
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    from crona.pettingzoo import parallel_env

    env = parallel_env("studio", team="crona", backend=backend, seed=0, horizon=25)
    assert env.observation_space("agent_0") is env.observation_space("agent_0")
    assert set(env.observation_space("agent_0").spaces) == {"pose", "audio", "instruction"}
    assert set(env.observation_space("agent_1").spaces) == {"pose", "depth", "instruction"}
    parallel_api_test(env, num_cycles=200)
    parallel_seed_test(lambda: parallel_env("studio", team="crona", backend=backend, seed=0, horizon=25))


def test_pettingzoo_agents_empty_at_episode_end(backend: str) -> None:
    from crona.pettingzoo import parallel_env

    env = parallel_env("studio", team="vla", backend=backend, horizon=2)
    env.reset(seed=0)
    _, _, _, trunc, _ = env.step({a: crona.TURN_LEFT for a in env.agents})
    assert env.agents == ["agent_0", "agent_1"]
    obs, _, _, trunc, _ = env.step({a: crona.TURN_LEFT for a in env.agents})
    assert trunc == {"agent_0": True, "agent_1": True} and all(type(v) is bool for v in trunc.values())
    assert env.agents == []
    assert obs["agent_0"]["pose"][3] == 2.0


def test_supersuit_vectorises_the_parallel_env(backend: str) -> None:
    """SuperSuit's Markov vector env over copies of the PettingZoo env (it copies by pickling)."""
    import supersuit as ss

    from crona.pettingzoo import parallel_env

    env = parallel_env("studio", team="vla", backend=backend, seed=3, horizon=4)
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 2, num_cpus=0, base_class="gymnasium")
    assert vec.num_envs == 4  # two copies × two agents
    obs, _ = vec.reset(seed=0)
    assert obs["depth"].shape == (4, 16, 16) and obs["depth"].dtype == np.float32
    truncations = 0
    for _ in range(9):
        obs, reward, term, trunc, _ = vec.step(np.array([crona.TURN_LEFT] * 4))
        assert reward.shape == (4,) and obs["pose"].shape == (4, 4)
        truncations += int(trunc.sum())
    assert truncations == 8, "both copies' agents truncate at steps 4 and 8"
    vec.close()


def test_pettingzoo_pickles(backend: str) -> None:
    from crona.pettingzoo import parallel_env

    env = parallel_env("studio", team="vla", backend=backend)
    copy = pickle.loads(pickle.dumps(env))
    a, _ = env.reset(seed=4)
    b, _ = copy.reset(seed=4)
    np.testing.assert_array_equal(a["agent_1"]["depth"], b["agent_1"]["depth"])


def test_sb3_check_env(backend: str) -> None:
    from stable_baselines3.common.env_checker import check_env

    check_env(CronaEnv("ranch", "single", backend=backend, horizon=40), warn=True)


def test_sb3_vec_env_flattens_agents(backend: str) -> None:
    from crona.sb3 import CronaSB3VecEnv

    env = CronaSB3VecEnv("studio", 3, "crona", backend=backend, seed=1, horizon=3)
    assert env.num_envs == 6
    obs = env.reset()
    assert obs["depth"].shape == (6, 16, 16) and obs["audio"].shape == (6, 2, 65, 26)
    # Agent 0 (audio) has no depth, agent 1 (vision) no audio: zero rows.
    assert not obs["depth"][0::2].any() and obs["depth"][1::2].any()
    assert not obs["audio"][1::2].any()
    np.testing.assert_array_equal(obs["agent"][:2], np.eye(2, dtype=np.float32))
    assert env.observation_space.contains({k: v[0] for k, v in obs.items()})
    for _ in range(3):
        obs, rewards, dones, infos = env.step(np.full(6, crona.TURN_LEFT))
    assert dones.all() and rewards.shape == (6,)
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"]["pose"][3] == 3.0
        assert info["episode"]["l"] == 3
    assert (obs["pose"][:, 3] == 0).all()


def test_sb3_ppo_learns_a_few_steps(backend: str) -> None:
    from stable_baselines3 import PPO

    from crona.sb3 import CronaSB3VecEnv

    env = CronaSB3VecEnv("studio", 2, "vla", backend=backend, seed=1)
    model = PPO("MultiInputPolicy", env, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=64)


def test_rsl_rl_vec_env_and_categorical(backend: str) -> None:
    import torch

    from crona.rsl_rl import CategoricalDistribution, CronaRslRlVecEnv

    env = CronaRslRlVecEnv("studio", 2, "vla", backend=backend, seed=0, horizon=3)
    obs = env.get_observations()
    assert obs.batch_size == torch.Size([4]) and obs["depth"].shape == (4, 1, 16, 16)
    for _ in range(3):
        obs, rew, dones, extras = env.step(torch.full((4, 1), float(crona.TURN_LEFT)))
    assert dones.all() and extras["time_outs"].all()
    assert extras["episode"]["Episode/timeout"].tolist() == [1.0, 1.0]
    d = CategoricalDistribution(1, 4)
    assert d.input_dim == 4
    logits = torch.zeros(5, 4, requires_grad=True)
    d.update(logits)
    a = d.sample()
    assert a.shape == (5, 1) and ((a >= 0) & (a < 4)).all()
    assert torch.allclose(d.log_prob(a), torch.full((5,), float(np.log(0.25))))
    assert torch.allclose(d.entropy, torch.full((5,), float(np.log(4))))
    assert torch.allclose(d.kl_divergence(d.params, d.params), torch.zeros(5))


def test_rsl_rl_ppo_runs(backend: str, tmp_path: object) -> None:
    from rsl_rl.runners import OnPolicyRunner

    from crona.rsl_rl import CronaRslRlVecEnv

    env = CronaRslRlVecEnv("studio", 2, "vla", backend=backend, seed=0)
    cfg = {
        "num_steps_per_env": 8,
        "save_interval": 1000,
        "obs_groups": {"actor": ["pose", "instruction", "agent"], "critic": ["pose", "instruction", "agent"]},
        "algorithm": {"class_name": "PPO", "num_learning_epochs": 1, "num_mini_batches": 2},
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": [32],
            "distribution_cfg": {"class_name": "crona.rsl_rl.CategoricalDistribution"},
        },
        "critic": {"class_name": "MLPModel", "hidden_dims": [32]},
        "logger": "tensorboard",
    }
    runner = OnPolicyRunner(env, cfg, log_dir=None, device="cpu")
    runner.learn(num_learning_iterations=2)


def test_subprocess_vector_env_of_pickled_envs(backend: str) -> None:
    """Gymnasium's AsyncVectorEnv ships a pickled env to each worker process."""
    env = CronaEnv("studio", "single", backend=backend, seed=3)
    vec = gymnasium.vector.AsyncVectorEnv([lambda: pickle.loads(pickle.dumps(env))] * 2, context="spawn")
    try:
        obs, _ = vec.reset(seed=[5, 5])
        np.testing.assert_array_equal(obs["depth"][0], obs["depth"][1])
        obs, reward, term, trunc, _ = vec.step(np.array([crona.MOVE_FORWARD, crona.MOVE_FORWARD]))
        assert obs["pose"].shape == (2, 4) and reward.shape == (2,)
    finally:
        vec.close()
