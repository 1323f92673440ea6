"""What an RL user of Stable-Baselines3 relies on: SB3's own env checker passes without a
warning, the frame is an image SB3's CNN takes, and ``kestrel.sb3.SB3VecEnv`` keeps SB3's
vector-env conventions while flying exactly as single environments do.

Stable-Baselines3 is a test dependency (``pip install './python[test]'``).
"""

import warnings
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.torch_layers import NatureCNN

import kestrel
from kestrel.sb3 import SB3VecEnv

ROOT = Path(__file__).resolve().parents[2]
TEST_1 = ROOT / "scenes" / "test_1.ron"
TEST_3 = ROOT / "scenes" / "test_3.ron"


@pytest.mark.parametrize("stack", [False, True])
def test_sb3_check_env_passes_without_warnings(stack):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(kestrel.DroneEnv(TEST_1, stack=stack))
    # The old shape is what SB3 warned about: the check above would fail on it.
    with pytest.warns(UserWarning, match="unconventional shape"):
        check_env(kestrel.DroneEnv(TEST_1, frame_layout="hw"))


def test_the_sb3_vec_env_flies_as_single_envs_and_resets_in_the_same_step():
    actions = [1, 0, 1, 2, 2, 1]
    vec = SB3VecEnv([TEST_1, TEST_3])
    vec.seed(40)
    obs = vec.reset()
    singles = [kestrel.DroneEnv(s) for s in (TEST_1, TEST_3)]
    expected = [env.reset(seed=40 + i)[0] for i, env in enumerate(singles)]
    ended = [False, False]
    for k in range(3000):
        for i in range(2):
            if not ended[i]:
                np.testing.assert_array_equal(obs["frame"][i], expected[i]["frame"])
                np.testing.assert_array_equal(obs["pose"][i], expected[i]["pose"])
        vec.step_async(np.array([actions[k % 6]] * 2))
        obs, rewards, dones, infos = vec.step_wait()
        assert rewards.dtype == np.float32 and len(infos) == 2
        for i, env in enumerate(singles):
            if ended[i]:
                continue
            o, r, te, tr, info = env.step(actions[k % 6])
            assert rewards[i] == np.float32(r) and dones[i] == (te or tr)
            assert infos[i]["TimeLimit.truncated"] == (tr and not te)
            if dones[i]:
                # SB3's same-step reset: the last frame aside, a new episode's first now.
                last = infos[i]["terminal_observation"]
                np.testing.assert_array_equal(last["frame"], o["frame"])
                assert infos[i]["outcome"] == info["outcome"] is not None
                assert obs["pose"][i][0] < 0.5 < o["pose"][0], "back at the start line"
                ended[i] = True
            else:
                expected[i] = o
        if all(ended):
            break
    assert all(ended)
    vec.close()


def test_ppo_trains_with_sb3s_cnn_on_the_frame():
    vec = SB3VecEnv([TEST_1, TEST_3])
    model = PPO("MultiInputPolicy", vec, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    extractors = model.policy.features_extractor.extractors
    assert isinstance(extractors["frame"], NatureCNN), "the frame is an image, not a flat vector"
    model.learn(64)
    obs = vec.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (2,) and set(action.tolist()) <= {0, 1, 2}
