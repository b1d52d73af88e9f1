"""methods.base: what every reward method declares and which hooks it may leave out."""

import pytest


def test_a_method_whose_reward_never_reaches_the_agent_has_no_reward_to_ask_for(tmp_path):
    """No neutral hook: the baseline and RoboCLIP (an end-of-episode bonus) implement no per-step reward, asking
    for one fails naming the method, and the runtime never asks (analyze's per-transition r^VLM is 0 for them)."""
    import numpy as np

    from runtime.config import resolve_config
    from runtime.run_parts import build_method
    from runtime.shaping import Shaping
    from tasks import get_task

    cfg = resolve_config({"suite": "cw10", "task": "window-close", "method": "task-only", "out": str(tmp_path)})
    task = get_task(cfg.suite, cfg.task)
    m = build_method(cfg, task)
    states = np.zeros((3, task.obs_dim), np.float32)
    from methods.base import NoStepReward

    with pytest.raises(NoStepReward, match="'task-only' has no per-step reward"):
        m.reward(states)
    r_vlm, learned = Shaping(m, None).per_transition(states, states, np.ones(3, np.float32), np.zeros(3))
    assert r_vlm.tolist() == [0.0, 0.0, 0.0] and learned.tolist() == [1.0, 1.0, 1.0]
