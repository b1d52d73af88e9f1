"""``python -m harness.random_returns``: uniform random episodes, seeded, merged into the stored table."""

from __future__ import annotations

import json

import numpy as np
import pytest

from harness.random_returns import main, random_episode_returns


def test_random_returns_are_seeded_and_merged_into_the_table(tmp_path) -> None:
    a = random_episode_returns("humanoid", "stand", 2, seed=3)
    assert a == random_episode_returns("humanoid", "stand", 2, seed=3)
    assert a != random_episode_returns("humanoid", "stand", 2, seed=4)
    out = tmp_path / "random.json"
    out.write_text(json.dumps({"tasks": {"cw10/push": {"mean": 1.0}}}))
    assert main(["--suite", "humanoid", "--tasks", "stand", "--episodes", "2", "--seed", "3", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert set(data["tasks"]) == {"cw10/push", "humanoid/stand"}  # other entries kept
    entry = data["tasks"]["humanoid/stand"]
    assert entry["mean"] == pytest.approx(np.mean(a), abs=1e-3) and entry["episodes"] == 2
    assert "humanoidbench" in entry["env_version"] and data["seed"] == 3
    with pytest.raises(SystemExit):
        main(["--episodes", "0", "--out", str(out)])
