"""Shared fixtures of the simulator tests."""

from __future__ import annotations

from collections.abc import Callable

import pytest


@pytest.fixture
def expert_wins() -> Callable[..., int]:
    """``expert_wins(env, seeds=10)``: episodes the task's scripted expert succeeds in on ``env``."""
    from xembody.envs.experts import expert_wins as wins

    return lambda env, seeds=10: wins(env, seeds)
