"""Visual observations (``obs.visual``): concat(state, encoder(frame)) by hand, reward models on the state part,
R3M's official checkpoint layout, open_clip image towers, one-line errors, run identity and the pixels grid."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.vec_env import DummyVecEnv

from core.config import to_dict
from core.rendering import SceneRenderer, capture_scene, capture_state
from harness.cli import main
from methods.base import RewardShape
from runtime.config import ObsConfig, resolve_config
from runtime.observations import VisualObservations
from runtime.run_parts import make_env_fn
from runtime.runs import RunDir, config_digest, identity, run_dir
from runtime.session import TrainingSession
from runtime.shaping import Shaping
from tasks import get_task
from tests.tiny_open_clip import TINY_NAME
from vlm.encoders import make_encoder
from vlm.encoders.fixed import ProjectionEncoder
from vlm.encoders.r3m import R3M

# ------------------------------------------------------------------------------------------ the test encoder


def _projection_by_hand(frames: np.ndarray) -> np.ndarray:
    """8 x 8 pixels at the tile centres, / 255, times W ~ N(0, 1) / sqrt(192) from default_rng(0)."""
    n, h, w = frames.shape[:3]
    rows = [int((i + 0.5) * h / 8) for i in range(8)]
    cols = [int((j + 0.5) * w / 8) for j in range(8)]
    x = np.stack([[[frames[k, r, c] for c in cols] for r in rows] for k in range(n)]).reshape(n, -1) / 255.0
    matrix = np.random.default_rng(0).standard_normal((192, 16)) / np.sqrt(192)
    return x @ matrix


def test_the_test_encoder_is_a_fixed_projection_of_a_grid_sample() -> None:
    frames = np.random.default_rng(1).integers(0, 256, (3, 40, 24, 3), dtype=np.uint8)
    enc = make_encoder("test")
    assert enc.embed_dim == 16 and enc.weights == "none"
    np.testing.assert_allclose(enc.encode(frames), _projection_by_hand(frames), rtol=1e-5, atol=1e-6)
    grey = np.full((1, 16, 16, 3), 51, np.uint8)  # a constant frame: 0.2 x W's column sums
    w = np.random.default_rng(0).standard_normal((192, 16)) / np.sqrt(192)
    np.testing.assert_allclose(enc.encode(grey)[0], 0.2 * w.sum(0), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="uint8"):
        enc.encode(frames.astype(np.float32))


# ------------------------------------------------------------------------- the wrappers against twin envs


def _short(task_key: str = "cw10/window-close", steps: int = 5, lookup=get_task):  # noqa: ANN001, ANN202
    """The task with episodes truncated after ``steps`` steps (episode ends come soon)."""
    task = lookup(*task_key.split("/"))
    return replace(task, make_env=lambda seed, render=False: TimeLimit(task.make_env(seed), steps))


class _Twin:
    """The same env built and stepped on its own, its frames rendered and encoded here, by hand."""

    def __init__(self, task, seed: int, size: int) -> None:  # noqa: ANN001
        self.task, self.env = task, task.make_env(seed)
        model, _ = task.handles(self.env)
        self.renderer = SceneRenderer(model, task.camera_rig, size, size)
        self.encoder = ProjectionEncoder()

    def observation(self, state: np.ndarray) -> np.ndarray:
        model, data = self.task.handles(self.env)
        self.renderer.set_scene(capture_scene(model))  # the renderer draws on its own model copy: the live scene
        self.renderer.set_state(capture_state(model, data))
        frame = self.renderer.render("corner2")
        return np.concatenate([np.asarray(state, np.float32), self.encoder.encode(frame[None])[0]])


def _same(obs: np.ndarray, expected: np.ndarray) -> None:
    """The state part exactly; the embedding up to float32 rounding (a batch of one here, of n_envs there)."""
    np.testing.assert_array_equal(obs[:39], expected[:39])
    np.testing.assert_allclose(obs[39:], expected[39:], rtol=1e-5, atol=1e-6)


def test_vector_env_observations_are_state_and_embedding_of_each_envs_frame() -> None:
    task = _short()
    visual = VisualObservations(ObsConfig(visual="test", width=32, height=32), task)
    assert (visual.view, visual.state_dim, visual.embed_dim, visual.width_total) == ("corner2", 39, 16, 55)
    venv = visual.vec_env(DummyVecEnv([make_env_fn(task, 7 + r, False, False, visual) for r in range(2)]))
    twins = [_Twin(task, 7 + r, 32) for r in range(2)]
    assert venv.observation_space.shape == (55,)
    obs = venv.reset()
    for r, twin in enumerate(twins):
        _same(obs[r], twin.observation(twin.env.reset()[0]))
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(7):
        actions = rng.uniform(-1, 1, (2, 4)).astype(np.float32)
        obs, _, dones, infos = venv.step(actions)
        for r, twin in enumerate(twins):
            state, _, terminated, truncated, _ = twin.env.step(actions[r])
            assert bool(dones[r]) == (terminated or truncated)
            if dones[r]:  # the final instant, rendered before the vector env reset the env
                ends += 1
                _same(infos[r]["terminal_observation"], twin.observation(state))
                state = twin.env.reset()[0]
            assert "terminal_frame" not in infos[r]
            _same(obs[r], twin.observation(state))
    assert ends == 2  # each env ended its first episode at step 5
    venv.close()
    for twin in twins:
        twin.renderer.close()


def test_the_evaluation_env_has_the_same_observations_and_restores_them() -> None:
    task = _short(steps=3)
    visual = VisualObservations(ObsConfig(visual="test", width=32, height=32), task)
    env = visual.single_env(make_env_fn(task, 3, False, False, visual)())
    twin = _Twin(task, 3, 32)
    initial = env.snapshot()
    first, _ = env.reset()
    _same(first, twin.observation(twin.env.reset()[0]))
    action = np.full(4, 0.5, np.float32)
    for _ in range(3):
        obs, _, terminated, truncated, info = env.step(action)
        _same(obs, twin.observation(twin.env.step(action)[0]))
        assert "terminal_frame" not in info
    assert truncated
    np.testing.assert_array_equal(env.restore(initial), first)  # the evaluation protocol's same first episode
    env.close()
    twin.renderer.close()


# ------------------------------------------------------------------------ reward models see the state part


class _Recorder:
    """A method stub whose r_VLM is the sum of what it is given (and which records the widths)."""

    shape = RewardShape(weight=0.5, per_step=True)

    def __init__(self) -> None:
        self.widths: list[int] = []

    def reward(self, states: np.ndarray) -> np.ndarray:
        self.widths.append(states.shape[-1])
        return states.sum(-1)


def test_shaping_cuts_every_scored_batch_to_the_state_part() -> None:
    obs = np.arange(10, dtype=np.float32).reshape(2, 5)
    rec = _Recorder()
    shaping = Shaping(rec, state_dim=3)
    np.testing.assert_allclose(shaping.r_vlm(obs), [0 + 1 + 2, 5 + 6 + 7])
    r_task, bonus = np.array([1.0, 2.0], np.float32), np.array([0.0, 0.25], np.float32)
    np.testing.assert_allclose(shaping.relabel_reward(obs, r_task, bonus), [1 + 0.5 * 3, 2 + 0.5 * 18 + 0.25])
    batch = shaping.batch_reward(lambda o, n, r, s: o.sum(-1) + 10 * n.sum(-1) + r + s)
    np.testing.assert_allclose(batch(obs, obs + 1, r_task, np.zeros(2)), [3 + 60 + 1, 18 + 210 + 2])
    assert rec.widths == [3, 3]
    plain = Shaping(rec)
    assert plain.states(obs) is obs and plain.batch_reward(len) is len


VISUAL_MVR = {  # 100-step episodes (`short_episodes`): episode ends, filmed episodes and updates come soon
    "method": "mvr", "suite": "cw10", "task": "window-close", "steps": 608, "env.n_envs": 2,
    "agent.learning_starts": 200, "eval.every": 304, "eval.episodes": 1, "checkpoint.every": 304,
    "agent.batch_size": 32, "agent.net_arch": "32,32", "agent.buffer_size": 20000, "agent.gradient_steps": 1,
    "log.progress": False, "log.tensorboard": False, "vlm.backbone": "synthetic", "synthetic.noise": 0.05,
    "mvr.render_every": 1, "mvr.segment_length": 16, "mvr.segment_stride": 16, "mvr.update_every": 300,
    "mvr.min_segments": 8, "mvr.pairs_per_epoch": 256, "mvr.batch_pairs": 64, "mvr.max_epochs": 3,
    "mvr.hidden": 32, "mvr.embed_dim": 16, "obs.visual": "test", "obs.width": 32, "obs.height": 32,
}
TIMING = ("wall_s", "relabel_s", "fit_s", "wall_time_s")


@pytest.fixture
def short_episodes(monkeypatch):  # noqa: ANN001, ANN201
    """The task registry's CW10 tasks with 100-step episodes (every frame is rendered: CPU time)."""
    import tasks

    real = tasks.get_task
    monkeypatch.setattr(tasks, "get_task", lambda suite, task: _short(f"{suite}/{task}", 100, real))
    return tasks.get_task


def _results(path: Path) -> dict:
    out: dict = {}
    for name in ("eval.csv", "updates.csv"):
        with open(path / name) as f:
            out[name] = [{k: v for k, v in row.items() if k not in TIMING} for row in csv.DictReader(f)]
    out["summary"] = {k: v for k, v in json.loads((path / "summary.json").read_text()).items() if k not in TIMING}
    return out


@pytest.mark.slow
def test_visual_run_rewards_from_states_relabels_them_and_resumes_exactly(tmp_path, monkeypatch,
                                                                          short_episodes) -> None:  # noqa: ANN001
    from tests.conftest import train_killed_then_resumed

    cfg = resolve_config({**VISUAL_MVR, "out": str(tmp_path / "whole")})
    task = short_episodes("cw10", "window-close")
    run = RunDir(run_dir(cfg))
    run.create(cfg, task)
    session = TrainingSession(cfg, task, run)
    method = session.method
    widths: set[int] = set()
    reward = method.reward
    monkeypatch.setattr(method, "reward", lambda s: widths.add(s.shape[-1]) or reward(s))
    episodes: list[int] = []
    on_episode = method.on_episode
    monkeypatch.setattr(method, "on_episode", lambda ep: episodes.append(ep.observations.shape[-1]) or on_episode(ep))
    session.learn()
    assert session.env.observation_space.shape == (55,) and session.buffer.observations.shape[-1] == 55
    assert widths == {39} and len(episodes) >= 4 and set(episodes) == {39}  # f(s), r_VLM, episodes: states only
    assert method.updates >= 1
    buf, rows = session.buffer, session.buffer.pos
    obs = buf.observations[:rows].reshape(-1, 55)
    assert np.abs(obs[:, 39:]).sum() > 0  # the embedding part is there
    expected = buf.task_rewards[:rows].reshape(-1) + method.shape.weight * reward(obs[:, :39])
    np.testing.assert_allclose(buf.rewards[:rows].reshape(-1), expected, rtol=1e-5, atol=1e-6)

    resumed = train_killed_then_resumed(resolve_config({**VISUAL_MVR, "out": str(tmp_path / "killed")}), monkeypatch)
    assert resumed.status == "resumed"
    assert _results(resumed.path) == _results(run.path)  # frames of the restored instants: the same observations


@pytest.mark.slow  # the final evaluation renders a 500-step episode at 224 x 224 on the CPU
def test_cli_run_with_the_test_encoder_records_the_observation_widths(tmp_path, capsys) -> None:
    argv = ["run", "--method", "mvr", "--backbone", "synthetic", "--suite", "cw10", "--task", "window-close",
            "--set", "obs.visual=test", "--steps", "64", "--out", str(tmp_path)]
    for kv in ("env.n_envs=2", "agent.learning_starts=32", "agent.batch_size=16", "agent.net_arch=16,16",
               "agent.gradient_steps=1", "agent.buffer_size=1000", "eval.episodes=1", "log.progress=false",
               "log.tensorboard=false"):
        argv += ["--set", kv]
    assert main(argv) == 0, capsys.readouterr().err
    path = tmp_path / "cw10/window-close/mvr/seed0"
    assert json.loads((path / "config.json").read_text())["obs"]["visual"] == "test"
    observation = json.loads((path / "meta.json").read_text())["observation"]
    assert observation["width"] == 39 + 16 and observation["state_width"] == 39
    assert observation["reward_input"] == "state: observation[:39]"
    visual = observation["visual"]
    assert (visual["encoder"], visual["view"], visual["embed_dim"], visual["frame"]) == ("test", "corner2", 16,
                                                                                       [224, 224])
    assert json.loads((path / "summary.json").read_text())["complete"]


# ------------------------------------------------------------------------------------------------- R3M


@pytest.mark.parametrize("depth, params, dim", [(18, 11_176_512, 512), (34, 21_284_672, 512),
                                                (50, 23_508_032, 2048)])
def test_r3m_resnets_have_torchvision_sizes_and_names(depth, params, dim) -> None:
    model = R3M(depth)  # torchvision's resnet<depth> without fc: its published parameter count minus fc's
    assert sum(p.numel() for p in model.parameters()) == params and model.out_dim == dim
    keys = set(model.state_dict())
    assert {"convnet.conv1.weight", "convnet.bn1.running_var", "convnet.layer4.0.downsample.0.weight",
            "convnet.layer2.0.downsample.1.num_batches_tracked"} <= keys
    assert not any(k.startswith("convnet.fc.") or k in ("mean", "std") for k in keys)


def _official_r3m_file(path: Path, model: R3M) -> None:
    """``model.pt`` as R3M's training code writes it: {"r3m": DataParallel state dict} with the language heads."""
    state = {f"module.{k}": v for k, v in model.state_dict().items()}
    state["module.lang_rew.pred.0.weight"] = torch.zeros(4, 3)
    state["module.lang_enc.model.embeddings.word_embeddings.weight"] = torch.zeros(5, 2)
    torch.save({"r3m": state}, path)


def test_r3m_checkpoint_in_the_official_layout_round_trips(tmp_path, monkeypatch) -> None:
    torch.manual_seed(0)
    src = R3M(18).train(False)
    for m in src.modules():  # running statistics that matter in eval mode
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.normal_(0, 0.1)
            m.running_var.uniform_(0.5, 2.0)
    _official_r3m_file(tmp_path / "model.pt", src)
    monkeypatch.setenv("MVR_HARNESS_R3M_18", str(tmp_path / "model.pt"))  # resolved like every weight file
    enc = make_encoder("r3m-18", device="cpu")
    assert enc.embed_dim == 512 and enc.weights == str(tmp_path / "model.pt")
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (2, 224, 224, 3), dtype=np.uint8)
    x = torch.from_numpy(frames).permute(0, 3, 1, 2).float() / 255.0
    with torch.no_grad():
        expected = src.convnet((x - mean) / std).numpy()
    np.testing.assert_allclose(enc.encode(frames), expected, rtol=1e-4, atol=1e-4)
    # another size: shorter side to 256 (bilinear, antialiased), centre crop 224, as R3M's forward does
    small = rng.integers(0, 256, (1, 120, 160, 3), dtype=np.uint8)
    x = torch.from_numpy(small).permute(0, 3, 1, 2).float() / 255.0
    x = F.interpolate(x, size=(256, 341), mode="bilinear", antialias=True, align_corners=False)[..., 16:240, 58:282]
    with torch.no_grad():
        expected = src.convnet((x - mean) / std).numpy()
    np.testing.assert_allclose(enc.encode(small), expected, rtol=1e-4, atol=1e-4)


def test_r3m_files_that_do_not_fit_fail_by_name(tmp_path, capsys, monkeypatch) -> None:
    from vlm.backbones.checkpoint import StateDictMismatchError, WeightsFileError

    model = R3M(18)
    state = {f"module.{k}": v for k, v in model.state_dict().items() if k != "convnet.layer1.0.conv1.weight"}
    torch.save({"r3m": state}, tmp_path / "missing.pt")
    with pytest.raises(StateDictMismatchError, match=r"missing keys \(1\): convnet.layer1.0.conv1.weight"):
        make_encoder("r3m-18", weights=str(tmp_path / "missing.pt"))
    _official_r3m_file(tmp_path / "r3m50.pt", R3M(50))  # another depth: shapes and keys differ
    with pytest.raises(StateDictMismatchError, match="shape mismatches"):
        make_encoder("r3m-18", weights=str(tmp_path / "r3m50.pt"))
    (tmp_path / "empty.pt").write_bytes(b"")
    with pytest.raises(WeightsFileError, match="empty.pt is not a valid checkpoint for r3m-18: the file is empty"):
        make_encoder("r3m-18", weights=str(tmp_path / "empty.pt"))
    monkeypatch.setenv("MVR_HARNESS_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("MVR_HARNESS_R3M_18", raising=False)
    argv = ["run", "--set", "obs.visual=r3m-18", "--steps", "16", "--out", str(tmp_path / "runs")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "harness weights fetch r3m-18" in err and "Traceback" not in err
    assert not (tmp_path / "runs" / "cw10").exists()  # a setup failure leaves no half-made run directory


# -------------------------------------------------------------------------------------------- open_clip


@pytest.mark.usefixtures("open_clip")
def test_clip_image_tower_is_the_clip_backbones_normalised_image_embedding() -> None:
    from vlm.backbones.preprocessing import clip_preprocess

    torch.manual_seed(0)
    enc = make_encoder(f"clip:{TINY_NAME}/test", random_weights=True)
    assert (enc.embed_dim, enc.image_size, enc.weights) == (16, 32, "random")
    frames = np.random.default_rng(0).integers(0, 256, (3, 48, 64, 3), dtype=np.uint8)
    with torch.inference_mode():
        ref = F.normalize(enc.backbone.model.encode_image(clip_preprocess(torch.from_numpy(frames), 32)), dim=-1)
    np.testing.assert_allclose(enc.encode(frames), ref.numpy(), atol=1e-5)

# --------------------------------------------------------------------------------------- errors, ids, grid


@pytest.mark.parametrize("value, fragment", [
    ("nope", "obs.visual='nope': unknown encoder 'nope'; valid encoders: test, r3m-18, r3m-34, r3m-50, "
             "clip:<model>/<tag>."),
    ("r3m50", "Did you mean 'r3m-50'?"),
    ("test:az045", "obs.visual='test:az045': unknown view 'az045' for cw10/window-close; this rig has: az000, "
                   "az090, az180, az270, corner, corner2"),
    ("r3m-50:", "empty view after ':'"),
    ("clip:ViT-B-32", "clip backbone names look like clip:<open_clip model>/<pretrained tag>"),
])
def test_bad_obs_visual_values_are_one_line_with_exit_2(value, fragment, tmp_path, capsys) -> None:
    rc = main(["run", "--suite", "cw10", "--task", "window-close", "--set", f"obs.visual={value}", "--steps", "16",
               "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and fragment in err and "Traceback" not in err, err


def test_a_state_run_keeps_its_id_and_a_visual_run_has_another() -> None:
    state = resolve_config({"method": "mvr", "steps": 1000})
    before = {k: v for k, v in to_dict(state).items() if k != "obs"}  # a config.json from before obs existed
    assert config_digest(before) == config_digest(state)
    assert not any(k.startswith("obs.") for k in identity(to_dict(state)))
    visual = resolve_config({"method": "mvr", "steps": 1000, "obs.visual": "r3m-50:corner2"})
    assert identity(to_dict(visual))["obs.visual"] == "r3m-50:corner2"
    assert config_digest(visual) != config_digest(state)
    assert ObsConfig(visual="clip:ViT-B-32/openai:topview").view == "topview"
    assert ObsConfig(visual="clip:ViT-B-32/openai").encoder == "clip:ViT-B-32/openai"


def test_the_pixels_grid_runs_tqc_and_mvr_on_cw10_with_r3m_features() -> None:
    from experiments import GRIDS
    from harness.sweep.expand import expand
    from harness.sweep.spec import SweepSpec
    from reports.references import load_reference

    grid = GRIDS["pixels"]
    assert grid.source == "tab:metaworld_pixel_followup"
    runs = expand(SweepSpec(blocks=grid.blocks), check_methods=False)
    assert len(runs) == 2 * 10 * 5
    assert {r.cfg.method for r in runs} == {"task-only", "mvr"} and {r.cfg.seed for r in runs} == set(range(5))
    assert {(r.cfg.obs.visual, r.cfg.label) for r in runs} == {("r3m-50:corner2", "visual=r3m-50-corner2")}
    main_ids = {r.id for r in expand(SweepSpec(blocks=GRIDS["main"].blocks), check_methods=False)}
    assert not main_ids & {r.id for r in runs}  # their own runs, in their own directories
    columns = {r.path.parts[-2] for r in runs}
    ref = load_reference("paper-pixel")
    assert {c.variant for c in ref.columns} == columns == {"default+visual=r3m-50-corner2"}
    assert [c.method for c in ref.columns] == ["task-only", "mvr"]
