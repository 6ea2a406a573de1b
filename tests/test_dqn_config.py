"""Tests of hrc_core.dqn_config: DQNConfig's defaults, the thesis preset, the checks, plain numbers
(moved from tests/test_agents.py with the class)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hrc_core.dqn_config import DQNConfig


def test_default_config_is_valid_and_frozen():
    cfg = DQNConfig()
    assert cfg.batch_size <= cfg.memory_size and cfg.learning_starts >= cfg.batch_size
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.gamma = 0.5  # type: ignore[misc]


def test_thesis_preset():
    cfg = DQNConfig.thesis()
    assert (cfg.hidden, cfg.gamma, cfg.batch_size, cfg.memory_size, cfg.target_sync) == (
        (8, 8), 0.1, 50, 100, 50)
    assert DQNConfig.thesis(gamma=0.9).gamma == 0.9


def test_every_field_has_a_docstring():
    import ast
    import inspect

    import hrc_core.dqn_config as mod
    tree = ast.parse(inspect.getsource(mod.DQNConfig))
    body = tree.body[0].body
    documented = {node.target.id for node, nxt in zip(body, body[1:])
                  if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr)
                  and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)}
    assert documented == {f.name for f in dataclasses.fields(DQNConfig)}


@pytest.mark.parametrize("field, value", [
    ("hidden", (8, 0)), ("hidden", (8.5,)), ("hidden", 8),
    ("gamma", -0.1), ("gamma", 1.5), ("gamma", float("nan")), ("lr", 0.0), ("lr", -1e-3),
    ("batch_size", 0), ("batch_size", 101), ("memory_size", 0), ("target_sync", 0),
    ("train_every", 0), ("train_every", 1.5), ("learning_starts", 49), ("loss", "l1"),
    ("max_grad_norm", 0.0), ("max_grad_norm", float("inf")), ("batch_size", True),
])
def test_invalid_config_raises_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"DQNConfig\.{field}\b"):
        DQNConfig(**{field: value})


def test_config_values_become_plain_python_numbers():
    cfg = DQNConfig(hidden=[np.int64(4), 4], gamma=np.float32(0.5), lr=np.float64(1e-3),
                    batch_size=np.int64(10), learning_starts=np.int32(10))
    assert cfg.hidden == (4, 4) and type(cfg.hidden) is tuple and type(cfg.hidden[0]) is int
    assert type(cfg.gamma) is float and type(cfg.lr) is float
    assert type(cfg.batch_size) is int and type(cfg.learning_starts) is int
