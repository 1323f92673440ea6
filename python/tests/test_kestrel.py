"""What a Python user relies on: a valid Gymnasium env, seeded episodes that replay bit for bit
and fly as the Rust trials do, the vector env, the dataset reader, and clear exceptions.

Run from the repository root after `pip install ./python`: `python -m pytest python/tests`.
The dataset test records a short session with the `record` binary: from `$KESTREL_BIN_DIR`
when set (`.ci/run` sets it), else through `cargo run --release`.
"""

import json
import os
import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import kestrel

ROOT = Path(__file__).resolve().parents[2]
TEST_1 = ROOT / "scenes" / "test_1.ron"
TEST_3 = ROOT / "scenes" / "test_3.ron"


def fly(env, seed, actions):
    """Observations, rewards and ends of one episode flying `actions` in turn (cycled)."""
    obs, info = env.reset(seed=seed)
    frames, poses, rewards = [obs["frame"].copy()], [obs["pose"].copy()], []
    for k in range(10_000):
        obs, reward, terminated, truncated, info = env.step(actions[k % len(actions)])
        frames.append(obs["frame"].copy())
        poses.append(obs["pose"].copy())
        rewards.append(reward)
        if terminated or truncated:
            return np.stack(frames), np.stack(poses), np.array(rewards), info
    raise AssertionError("the scene's timeout ends every episode")


def test_check_env_passes():
    # Made through the registry, so that check_env can also try every render mode.
    env = gym.make("kestrel/Drone-v0", scene=str(TEST_1), render_mode="rgb_array").unwrapped
    check_env(env)
    env.reset(seed=0)
    assert env.render().shape == (120, 160, 3)
    stacked = gym.make("kestrel/Drone-v0", scene=str(TEST_1), stack=True).unwrapped
    check_env(stacked)
    obs, _ = stacked.reset(seed=3)
    assert obs["frame"].shape == (120, 160, 15)
    # Early in an episode the stack repeats its oldest (the only) frame.
    assert (obs["frame"] == obs["frame"][..., -1:]).all()


def test_every_frame_layout_holds_the_same_pixels():
    actions = [1, 0, 0, 2, 1]
    seen = {}
    for layout, stack, shape in [
        ("hwc", False, (120, 160, 1)),
        ("chw", False, (1, 120, 160)),
        ("hw", False, (120, 160)),
        ("hwc", True, (120, 160, 15)),
        ("chw", True, (15, 120, 160)),
        ("hw", True, (15, 120, 160)),
    ]:
        env = kestrel.DroneEnv(TEST_1, stack=stack, frame_layout=layout)
        assert env.observation_space["frame"].shape == shape
        frames = fly(env, 7, actions)[0][:40]
        assert frames.shape[1:] == shape and frames.dtype == np.uint8
        # Back to (time, channel, height, width) to compare the layouts pixel for pixel.
        chw = frames.transpose(0, 3, 1, 2) if layout == "hwc" else frames.reshape(len(frames), -1, 120, 160)
        seen.setdefault(stack, []).append(chw)
    for stack, arrays in seen.items():
        for a in arrays[1:]:
            np.testing.assert_array_equal(a, arrays[0])
    # The stack's newest channel is the single frame of the same step.
    np.testing.assert_array_equal(seen[True][0][:, -1], seen[False][0][:, 0])
    assert (seen[True][0][5:, 0] != seen[True][0][5:, -1]).any(), "the stack moves"
    vec = kestrel.DroneVectorEnv([TEST_1, TEST_3], stack=True, frame_layout="chw")
    assert vec.reset(seed=1)[0]["frame"].shape == (2, 15, 120, 160)
    with pytest.raises(ValueError, match="frame_layout must be one of hwc, chw, hw, not 'nhwc'"):
        kestrel.DroneEnv(TEST_1, frame_layout="nhwc")


def test_seeded_reset_replays_an_episode_bit_for_bit():
    env = kestrel.DroneEnv(TEST_1, renderer="cpu")
    actions = [1, 1, 1, 0, 0, 1, 2, 2, 2, 1]
    a = fly(env, 11, actions)
    b = fly(env, 11, actions)
    for x, y in zip(a[:3], b[:3]):
        assert x.shape == y.shape and (x == y).all()
    assert a[3] == b[3]
    c = fly(env, 12, actions)
    assert c[1].shape != a[1].shape or not (c[1] == a[1]).all(), "another seed, another start"
    # The frames show the scene: not blank.
    assert a[0].std() > 5


def test_rewards_sum_to_progress_and_the_episode_ends_as_documented():
    env = kestrel.DroneEnv(TEST_1, renderer=None)
    obs, info = env.reset(seed=5)
    assert set(obs) == {"pose"} and info["outcome"] is None
    start_x, total = float(obs["pose"][0]), 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(1)
        total += reward
        if terminated or truncated:
            break
    failed = info["outcome"] in ("collision", "out_of_bounds")
    penalty = kestrel.COLLISION_PENALTY if failed else 0.0
    assert total == pytest.approx(float(obs["pose"][0]) - start_x - penalty, abs=1e-3)
    assert terminated == (info["outcome"] in ("collision", "out_of_bounds", "success"))
    assert truncated == (info["outcome"] == "timeout")
    if info["outcome"] == "collision":
        assert info["clearance"] < 0.05
    with pytest.raises(RuntimeError, match="reset"):
        env.step(1)


def test_rounding_the_end_of_a_wall_is_out_of_bounds_not_success(tmp_path):
    # Turn round (3 s of left at 60 deg/s), fly back past the walls' back ends at x = -3,
    # turn round again outside them and fly to the goal line along the wall's outer side.
    scene = tmp_path / "open.ron"
    scene.write_text('(name: "open", start: (jitter_z: 0.0, jitter_yaw_deg: 0.0))')
    env = kestrel.DroneEnv(scene, renderer=None)
    actions = [0] * 45 + [1] * 53 + [2] * 45 + [1] * 2000
    obs, _ = env.reset(seed=0)
    start_x, total = float(obs["pose"][0]), 0.0
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        if terminated or truncated:
            break
    assert info["outcome"] == "out_of_bounds", info
    assert terminated and not truncated
    assert -3.2 < float(obs["pose"][0]) <= -3.0, "ends where it leaves, behind the walls"
    progress = float(obs["pose"][0]) - start_x
    assert total == pytest.approx(progress - kestrel.COLLISION_PENALTY, abs=1e-3)


@pytest.mark.parametrize("scene", [TEST_1, TEST_3])
def test_the_expert_in_drone_env_flies_the_rust_trial(scene):
    for seed in (0, 7):
        env = kestrel.DroneEnv(scene, renderer="cpu")
        expert = kestrel.policy("expert")
        env.reset(seed=seed)
        decisions = 0
        while True:
            _, _, terminated, truncated, info = env.step(expert.act(env))
            decisions += 1
            if terminated or truncated:
                break
        rust = kestrel.trial(scene, "expert", seed)
        assert info["outcome"] == rust["outcome"]
        assert info["farthest_x"] == rust["farthest_x"]
        assert info["time_s"] == rust["time_s"]
        assert info["min_clearance"] == rust["min_clearance"]
        assert decisions == rust["decisions"]


def test_the_vector_env_equals_single_envs_and_autoresets():
    actions = [1, 1, 0, 1, 2, 1]
    vec = kestrel.DroneVectorEnv([TEST_1, TEST_3], renderer="cpu")
    assert vec.num_envs == 2
    obs, infos = vec.reset(seed=[4, 9])
    assert obs["frame"].shape == (2, 120, 160, 1) and obs["pose"].shape == (2, 3)
    assert vec.observation_space.contains(obs)
    singles = [kestrel.DroneEnv(s, renderer="cpu") for s in (TEST_1, TEST_3)]
    for env, s, o in zip(singles, (4, 9), (obs["frame"][0], obs["frame"][1])):
        assert (env.reset(seed=s)[0]["frame"] == o).all()
    single_done, just_ended, autoresets = [False, False], [False, False], 0
    for k in range(2000):
        obs, rewards, terminated, truncated, infos = vec.step([actions[k % 6]] * 2)
        assert rewards.dtype == np.float64 and terminated.dtype == truncated.dtype == np.bool_
        batched = {}
        for i, env in enumerate(singles):
            if just_ended[i]:
                # Next-step autoreset: a new episode, not this action.
                assert infos["outcome"][i] is None and rewards[i] == 0.0 and not terminated[i]
                autoresets += 1
            elif not single_done[i]:
                o, r, te, tr, info = env.step(actions[k % 6])
                assert (o["frame"] == obs["frame"][i]).all() and (o["pose"] == obs["pose"][i]).all()
                assert (r, te, tr) == (rewards[i], terminated[i], truncated[i])
                assert info["outcome"] == infos["outcome"][i]
                batched = vec._add_info(batched, info, i)
                single_done[i] = te or tr
        if batched and batched["_outcome"].all():
            # Both flew this step: the infos are Gymnasium's batching of theirs, dtypes and masks too.
            assert infos.keys() == batched.keys()
            for key, value in batched.items():
                assert infos[key].dtype == value.dtype and (infos[key] == value).all(), key
        just_ended = list(terminated | truncated)
        if autoresets == 2:
            break
    assert single_done == [True, True] and autoresets == 2
    vec.close()
    with pytest.raises(ValueError, match="autoreset_mode must be NextStep or SameStep, not Disabled"):
        kestrel.DroneVectorEnv([TEST_1], autoreset_mode="Disabled")


def test_a_learned_policy_acts_from_python_and_checks_its_camera():
    env = kestrel.DroneEnv(TEST_1, renderer="cpu")
    net = kestrel.policy(f"cnn:{ROOT / 'assets' / 'models' / 'cnn'}")
    env.reset(seed=1)
    for _ in range(30):
        action = net.act(env)
        assert action in (0, 1, 2)
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    blind = kestrel.DroneEnv(TEST_1, renderer=None)
    blind.reset(seed=1)
    with pytest.raises(ValueError, match="camera"):
        net.act(blind)
    with pytest.raises(ValueError, match="unknown policy `nope`"):
        kestrel.policy("nope")
    assert "expert" in kestrel.policies()


def test_shipped_maps_and_models_resolve_by_name_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    named = kestrel.DroneEnv("test_1", renderer="cpu")
    by_path = kestrel.DroneEnv(TEST_1, renderer="cpu")
    net = kestrel.policy("cnn:assets/models/cnn")
    # The bundled 3D-CNN is an ensemble: its ensemble.json and members come from the package.
    ensemble = kestrel.policy("3dcnn:3dcnn")
    on_disk = kestrel.policy(f"3dcnn:{ROOT / 'assets' / 'models' / '3dcnn'}")
    for env in (named, by_path):
        env.reset(seed=2)
    for _ in range(20):
        actions = [net.act(env) for env in (named, by_path)]
        assert actions[0] == actions[1]
        assert ensemble.act(named) == on_disk.act(by_path)
        steps = [env.step(actions[0]) for env in (named, by_path)]
        np.testing.assert_array_equal(steps[0][0]["frame"], steps[1][0]["frame"])
    with pytest.raises(FileNotFoundError, match="test_1, test_2"):
        kestrel.DroneEnv("test_9")


def record_session(out: Path):
    bin_dir = os.environ.get("KESTREL_BIN_DIR")
    args = ["--headless", "--policy", "expert", "--minutes", "0.6", "--seed", "3", "--out", str(out)]
    if bin_dir:
        cmd = [str(Path(bin_dir) / "record"), *args]
    else:
        cmd = ["cargo", "run", "--release", "--quiet", "--bin", "record", "--", *args]
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)


def test_the_dataset_reader_gives_the_recorded_frames_and_labels(tmp_path):
    out = tmp_path / "session"
    record_session(out)
    data = kestrel.read_dataset(out)
    manifest = json.loads((out / "manifest.json").read_text())
    assert data.episodes == manifest["episodes"] and len(data.episodes) >= 2
    assert data.frames.shape == (manifest["frames_written"], 120, 160)
    assert len(data) == manifest["frames_written"] and data.complete.all()
    first = out / "episodes" / data.episodes[0]
    raw = np.fromfile(first / "frames.u8", dtype=np.uint8).reshape(-1, 120, 160)
    n0 = int((data.episode == 0).sum())
    assert (data.frames[:n0] == raw[:n0]).all()
    rows = (first / "labels.csv").read_text().splitlines()
    header, body = rows[0].split(","), [r.split(",") for r in rows[1 : n0 + 1]]
    label = header.index("label")
    assert [kestrel.ACTIONS[i] for i in data.labels[:n0]] == [r[label] for r in body]
    assert set(np.unique(data.labels)) <= {0, 1, 2} and data.pilot == "expert"
    assert data.trainable.all() and not data.takeover.any(), "the expert labels every frame"
    assert data.aim.shape == data.labels.shape and np.isnan(data.aim).all(), "it plans no aim"

    # A complete episode whose frames file was cut is reported, naming the file, and the
    # other episodes stay readable; a bad manifest is an error naming it.
    with open(first / "frames.u8", "r+b") as f:
        f.truncate(120 * 160 * 5 + 7)
    cut = kestrel.read_dataset(out)
    assert len(cut.problems) == 1 and "frames.u8" in cut.problems[0]
    assert cut.episodes == data.episodes[1:] and len(cut) == len(data) - n0
    (out / "manifest.json").write_text("{ not json")
    with pytest.raises(kestrel.DatasetFileError, match="manifest.json"):
        kestrel.read_dataset(out)


def test_bad_scenes_raise_python_exceptions_naming_file_and_line(tmp_path):
    with pytest.raises(FileNotFoundError, match="no_such.ron"):
        kestrel.DroneEnv(tmp_path / "no_such.ron")
    bad = tmp_path / "bad.ron"
    bad.write_text('(\n    name: "bad",\n    length: "long",\n)\n')
    with pytest.raises(kestrel.SceneFileError, match=r"bad\.ron:3:\d+"):
        kestrel.DroneEnv(bad)
    impossible = tmp_path / "impossible.ron"
    impossible.write_text('(name: "x", width: 0.3)\n')
    with pytest.raises(kestrel.SceneFileError, match="impossible.ron"):
        kestrel.DroneVectorEnv([TEST_1, impossible])
    with pytest.raises(ValueError, match="renderer"):
        kestrel.DroneEnv(TEST_1, renderer="gpu")
    env = kestrel.DroneEnv(TEST_1, renderer=None)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(3)
    # The interpreter is still here, and the env still works.
    assert isinstance(env.step(1)[1], float)


def test_gymnasium_make_builds_the_env_with_its_wrappers():
    env = gym.make("kestrel/Drone-v0", scene=str(TEST_1), renderer=None, max_episode_steps=5)
    assert isinstance(env.unwrapped, kestrel.DroneEnv)
    env.reset(seed=0)
    for _ in range(5):
        *_, truncated, _ = env.step(1)
    assert truncated
    expert = kestrel.policy("expert")
    env.reset(seed=0)
    assert expert.act(env) in (0, 1, 2), "policies act through wrappers"


def test_summary_prints_the_rust_report_tables():
    text = kestrel.summary(
        [("net", "test_1", "success", 24.0), ("net", "test_1", "collision", 10.0),
         ("net", "test_2", "timeout", 5.5)]
    )
    assert text.startswith("Success rate (thesis Table 7)")
    assert "| net | 50% (1/2) [9–91] | 0% (0/1) [0–79] |" in text
    assert "| net | 17.00 | 5.50 |" in text
    with pytest.raises(ValueError, match="outcome"):
        kestrel.summary([("net", "test_1", "crashed", 1.0)])


def test_dagger_runs_from_python_as_the_command_does_and_refuses_bad_flags(tmp_path):
    out = tmp_path / "dagger"
    chosen = kestrel.dagger(
        out,
        model="dnn",
        rounds=1,
        minutes=0.1,
        iterations=3,
        round_iterations=2,
        scene=ROOT / "scenes" / "train.ron",
        validation=f"{ROOT / 'scenes' / 'validation.ron'}:1",
    )
    rounds = (out / "rounds.csv").read_text().splitlines()
    assert len(rounds) == 3 and rounds[0].startswith("round,beta,frames,validation_success")
    assert chosen["chosen_on"] == ["validation"] and chosen["round"] in (0, 1)
    assert Path(chosen["model"]) == out / f"round-{chosen['round']}" / "model"
    # A flag the command does not have is a ValueError naming it; nothing is written.
    with pytest.raises(ValueError, match="--colour"):
        kestrel.dagger(tmp_path / "bad", model="dnn", colour="red")
    # A setting out of range is refused by the run, naming the flag.
    with pytest.raises(RuntimeError, match="--beta"):
        kestrel.dagger(tmp_path / "bad", model="dnn", beta=2.0)
    assert not (tmp_path / "bad").exists()



def test_a_human_gated_session_reads_its_takeovers_as_the_only_labels(tmp_path):
    out = tmp_path / "hg"
    kestrel.dagger(
        out,
        model="dnn",
        rounds=1,
        minutes=0.3,
        iterations=3,
        round_iterations=2,
        gate="human",
        teacher="human-sim:seed=2",
        scene=ROOT / "scenes" / "train.ron",
        validation=f"{ROOT / 'scenes' / 'validation.ron'}:1",
    )
    demos = kestrel.read_dataset(out / "round-0" / "data")
    assert demos.trainable.all() and not demos.takeover.any()
    gated = kestrel.read_dataset(out / "round-1" / "data")
    assert gated.takeover.any(), "the person took over from the barely trained student"
    assert (gated.trainable == gated.takeover).all()
    assert gated.takeover.tolist() == [f == "takeover" for f in gated.flown_by]
    watched = ~gated.takeover
    assert (gated.labels[watched] == gated.executed[watched]).all()
