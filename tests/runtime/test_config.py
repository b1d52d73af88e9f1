"""Config defaults are the paper's; overrides parse by type; bad keys and values fail with clear messages."""

import json

import pytest

from core.config import ConfigError, apply_overrides, field_docs, parse_set_args, to_dict
from runtime.config import SMOKE_PRESET, RunConfig, all_keys, config_class, default_config, from_dict, resolve_config


def test_defaults_equal_the_papers_hyperparameter_table():
    a = RunConfig().agent
    assert a.name == "tqc" and a.backend == "sbx"
    assert (a.learning_rate_start, a.learning_rate_end) == (6e-4, 5e-5)
    assert a.batch_size == 256
    assert a.buffer_size == 1_000_000
    assert (a.train_every, a.gradient_steps) == (16, 16)
    assert a.tau == 0.01 and a.gamma == 0.99
    assert a.use_sde and a.sde_sample_freq == 4
    assert a.n_quantiles == 50 and a.top_quantiles_to_drop_per_net == 5
    assert a.net_arch == (256, 256, 256)
    assert a.learning_starts == 10_000
    cfg = RunConfig()
    assert cfg.env.n_envs == 8
    assert (cfg.eval.every, cfg.eval.episodes) == (100_000, 10)
    assert (cfg.render.width, cfg.render.height) == (224, 224)
    assert cfg.vlm.batch_size == 32


def test_paper_budget_fills_steps_and_explicit_steps_mean_custom():
    assert resolve_config({}, paper_budget=1_000_000).steps == 1_000_000
    cfg = resolve_config({"steps": 5000}, paper_budget=1_000_000)
    assert cfg.steps == 5000 and cfg.budget == "custom"
    smoke = resolve_config({"budget": "smoke"}, paper_budget=10_000_000)
    assert smoke.steps == SMOKE_PRESET["steps"] and smoke.agent.learning_starts == 1000


def test_every_field_has_a_docstring():
    missing = [key for key, _, _, doc in all_keys() if not doc]
    assert missing == []
    assert "Transitions per gradient step" in field_docs(type(RunConfig().agent))["batch_size"]


def test_overrides_parse_to_the_field_types():
    cfg = apply_overrides(RunConfig(), {"agent.batch_size": "128", "agent.tau": "0.005", "agent.use_sde": "false",
                                        "agent.net_arch": "64,64", "eval.every": "1e4", "variant": "none"})
    assert cfg.agent.batch_size == 128 and cfg.agent.tau == 0.005 and cfg.agent.use_sde is False
    assert cfg.agent.net_arch == (64, 64) and cfg.eval.every == 10_000 and cfg.variant is None


@pytest.mark.parametrize(
    "overrides, fragment",
    [
        ({"agent.batchsize": "3"}, "unknown config key 'agent.batchsize'. Did you mean: agent.batch_size"),
        ({"agent.batch_size": "abc"}, "agent.batch_size='abc' is not valid; expected an integer"),
        ({"agent.batch_size": "1.5"}, "expected an integer"),
        ({"agent.name": "ppo"}, "agent.name='ppo' is not valid; choose one of: tqc, sac"),
        ({"agent.tau": "2"}, "agent.tau must be in (0.0, 1.0], got 2.0"),
        ({"agent.batch_size": "0"}, "agent.batch_size must be a positive integer, got 0"),
        ({"steps": "-5"}, "steps must be a positive number of environment steps, got -5"),
        ({"agent.train_every": "12"}, "agent.train_every (12) must be a multiple of env.n_envs (8)"),
        ({"vlm.device": "tpu"}, "vlm.device must be auto, cpu, cuda or cuda:N; got 'tpu'"),
        ({"method": "mvr", "mvr.device": "gpu"}, "mvr.device must be auto, cpu, cuda or cuda:N; got 'gpu'"),
        ({"method": "mvr", "mvr.segments_per_batch": "1"},
         "mvr.segments_per_batch must be 0 (independent pairs) or >= 2, got 1"),
        ({"method": "mvr", "mvr.weight": "nan"}, "mvr.weight must be a finite number, got nan"),
        ({"agent.tau": "inf"}, "agent.tau must be a finite number, got inf"),
        ({"agent.ent_coef": "nan"}, "agent.ent_coef must be a positive finite float, got 'nan'"),
        ({"steps": "inf"}, "steps='inf' is not valid; expected an integer"),
        ({"mvr.weight": "0.5"}, "It belongs to method 'mvr''s section; this run's method is 'task-only'"),
        ({"method": "mvr", "variant": "bogus"}, "unknown variant of method 'mvr' 'bogus'; valid variants of method"),
        ({"method": "nope"}, "method='nope': unknown method 'nope'; valid methods: mvr, task-only"),
        ({"label": "a/b"}, "label must be a non-empty name without '/'"),
        ({"budget": "huge"}, "budget='huge' is not valid; choose one of: paper, smoke, custom"),
        ({"agent.top_quantiles_to_drop_per_net": "50"}, "must be in [0, agent.n_quantiles=50)"),
    ],
)
def test_bad_values_name_the_key_and_the_valid_range(overrides, fragment):
    with pytest.raises((ConfigError, KeyError)) as err:
        resolve_config(overrides, paper_budget=1000)
    assert fragment in str(err.value)


def test_set_args_need_key_value():
    assert parse_set_args(["a.b=1", "c= x "]) == {"a.b": "1", "c": "x"}
    with pytest.raises(ConfigError, match="--set expects key=value"):
        parse_set_args(["agent.batch_size"])


def test_config_file_toml_and_json(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text('seed = 3\n[agent]\nbatch_size = 64\n[eval]\nepisodes = 2\n')
    cfg = resolve_config({"agent.batch_size": "32"}, toml, paper_budget=1000)
    assert (cfg.seed, cfg.agent.batch_size, cfg.eval.episodes) == (3, 32, 2)  # --set wins over the file
    js = tmp_path / "c.json"
    js.write_text(json.dumps({"agent.gamma": 0.9}))
    assert resolve_config({}, js).agent.gamma == 0.9
    with pytest.raises(ConfigError, match="does not exist"):
        resolve_config({}, tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("seed = = 1")
    with pytest.raises(ConfigError, match="is not valid TOML"):
        resolve_config({}, bad)


def test_to_dict_round_trips():
    cfg = resolve_config({"agent.net_arch": "8,8", "variant": "sparse", "steps": "100"})
    assert from_dict(to_dict(cfg)) == cfg


def test_a_run_config_holds_only_its_methods_section():
    assert not hasattr(default_config("task-only"), "mvr") and default_config("task-only").method_config is None
    mvr = default_config("mvr")
    assert mvr.method_config is mvr.mvr and mvr.mvr.weight == 0.1 and not hasattr(mvr, "vlm_rm")
    assert config_class("mvr") is type(mvr) and issubclass(config_class("mvr"), RunConfig)
    assert set(to_dict(resolve_config({"method": "vlm-rm"}))) >= {"vlm_rm", "agent", "label"}
    assert "mvr" not in to_dict(resolve_config({"method": "vlm-rm"}))
    # the state-model fields are one shared definition, the keys stay per method
    keys = {k for k, *_ in all_keys()}
    assert {"vlm_rm.lr", "roboclip.lr", "furl.lr", "furl.patience", "mvr.lr"} <= keys
    docs = field_docs(type(resolve_config({"method": "vlm-rm"}).vlm_rm))
    assert docs["lr"] == "AdamW learning rate of the state model."


def _float_keys():
    from methods import METHODS

    out = []
    for key, typ, _, _ in all_keys():
        if typ is float:
            head = key.split(".", 1)[0]
            owner = next((i.name for i in METHODS.infos() if i.section == head), "task-only")
            out.append((owner, key))
    return out


@pytest.mark.parametrize("method, key", _float_keys())
@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_every_float_field_refuses_nan_and_infinities(method, key, bad):
    with pytest.raises(ConfigError, match=f"{key} must be a finite number"):
        resolve_config({"method": method, key: bad})


@pytest.mark.parametrize(
    "overrides, fragment",
    [  # values as the Python API and config files pass them: the field's kind or nothing
        ({"agent.batch_size": True}, "agent.batch_size=True is not valid; expected an integer"),
        ({"agent.batch_size": 64.5}, "agent.batch_size=64.5 is not valid; expected an integer"),
        ({"agent.batch_size": [64]}, "agent.batch_size=[64] is not valid; expected an integer"),
        ({"agent.gamma": False}, "agent.gamma=False is not valid; expected a number"),
        ({"agent.ent_coef": [0.1]}, "agent.ent_coef=[0.1] is not valid; expected a string"),
        ({"log.progress": 1}, "log.progress=1 is not valid; expected true or false"),
        ({"agent.net_arch": [True, 64]}, "agent.net_arch=[True, 64] is not valid; expected comma-separated integers"),
        ({"method": "mvr", "mvr.views": ("az000", 1)}, "mvr.views=('az000', 1) is not valid; expected comma-separated"),
        ({"agent.name": ["tqc"]}, "agent.name=['tqc'] is not valid; choose one of: tqc, sac"),
        ({"agent.learning_rate_end": 0.01}, "agent.learning_rate_end (0.01) must be <= agent.learning_rate_start"),
        ({"agent.buffer_size": 100}, "agent.buffer_size (100) must be >= agent.batch_size (256)"),
        ({"steps": 10**10}, "steps must be at most 1,000,000,000"),
        ({"seed": 2**31}, "seed must be at most 2,147,483,647"),
        ({"synthetic.bias": "az180"}, "synthetic.bias expects view=value pairs"),
        ({"vlm.synthetic_bias": "az180"}, "synthetic.bias expects view=value pairs"),  # the old key reads as it
        ({"vlm.backbone": "bogus"}, "vlm.backbone: unknown backbone 'bogus'"),
        ({"out": ""}, "out must be a directory path, got ''"),
    ],
)
def test_api_values_of_the_wrong_kind_or_out_of_relation_fail(overrides, fragment):
    with pytest.raises(ConfigError) as err:
        resolve_config(overrides, paper_budget=1000)
    assert fragment in str(err.value)


def test_int_text_keeps_its_precision_and_integral_floats_pass():
    cfg = resolve_config({"seed": "2147483647", "agent.batch_size": 64.0, "eval.every": "1_000", "steps": 1e6})
    assert (cfg.seed, cfg.agent.batch_size, cfg.eval.every, cfg.steps) == (2**31 - 1, 64, 1000, 10**6)


def test_out_must_be_a_writable_directory(tmp_path):
    (tmp_path / "f").write_text("x")
    assert resolve_config({"out": str(tmp_path / "new" / "runs")}).out == str(tmp_path / "new" / "runs")
    assert not (tmp_path / "new").exists()  # checking creates nothing
    for out, fragment in ((tmp_path / "f", "is a file, not a directory"), (tmp_path / "f" / "runs", "is under a file"),
                          ("/proc/harness-runs", "is not writable")):
        with pytest.raises(ConfigError, match=fragment):
            resolve_config({"out": str(out)})


def test_config_files_must_be_a_table_in_text(tmp_path):
    from core.config import load_config_file

    for name, content, fragment in (("a.json", b"[1]", "not an array"), ("b.json", b"null", "not null"),
                                    ("c.toml", b"\xff\xfe", "is not a TOML text file"),
                                    ("d.yml", b"a: 1", "is neither .toml nor .json")):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(ConfigError, match=fragment):
            load_config_file(tmp_path / name)
    with pytest.raises(ConfigError, match="is a directory"):
        load_config_file(tmp_path)


def test_check_devices_names_the_key_and_the_devices_there(monkeypatch):
    import torch

    from runtime.config import check_devices

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    check_devices(resolve_config({"method": "mvr", "vlm.device": "cpu", "mvr.device": "auto"}))
    with pytest.raises(ConfigError, match=r"mvr.device='cuda': CUDA is not available on this machine; valid devices "
                                          r"here: auto, cpu"):
        check_devices(resolve_config({"method": "mvr", "mvr.device": "cuda"}))
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    check_devices(resolve_config({"vlm.device": "cuda:1"}))
    with pytest.raises(ConfigError, match=r"vlm.device='cuda:2': this machine has 2 CUDA device\(s\); valid devices "
                                          r"here: auto, cpu, cuda, cuda:0, cuda:1"):
        check_devices(resolve_config({"vlm.device": "cuda:2"}))
