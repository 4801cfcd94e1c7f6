"""The batch's output buffers are declared once, in the core (``_core.BATCH_OUTPUTS``), and
read by name: the Python dataclass is checked against the declaration, allocated from it, and
a buffer missing or of the wrong kind is refused naming it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uam_gym import _config, _core
from uam_gym.envs.batch import Buffers, SeedStreams


def test_the_buffers_are_the_cores_declaration():
    names = [f.name for f in dataclasses.fields(Buffers)]
    assert names == [name for name, *_ in _core.BATCH_OUTPUTS]
    b = Buffers.allocate(3)
    for name, dtype, shape, _ in _core.BATCH_OUTPUTS:
        a = getattr(b, name)
        assert a.dtype == np.dtype(dtype) and a.shape == (3, *shape) and a.flags.c_contiguous
    assert b.obs.shape == (3, _core.OBS_DIM)
    assert b.info.shape == (3, len(_core.INFO_KEYS), _core.NDOF)


def test_a_dataclass_that_drifts_from_the_core_is_refused():
    @dataclasses.dataclass(eq=False)
    class Old(Buffers):
        extra: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(1))

    with pytest.raises(TypeError, match="the core's batch writes"):
        Old.allocate(2)


def _batch(n: int = 2):
    settings = _config.settings("residual", {"scenario": "paper"})
    batch = _core.AgentBatch(settings.config, settings.scenario, n)
    streams = SeedStreams(n)
    for k in range(n):
        streams.seed(k, k)
        streams.draw(k)
    return batch, streams.seeds


def test_a_missing_or_wrong_buffer_is_named():
    batch, seeds = _batch()
    good = Buffers.allocate(2)
    batch.reset(seeds, None, None, good)

    class Partial:
        obs = good.obs

    with pytest.raises(ValueError, match="out: has no buffer 'reward'"):
        batch.reset(seeds, None, None, Partial())
    wrong = dataclasses.replace(good, reward=np.zeros(2, np.float32))
    with pytest.raises(ValueError, match=r"reward: must be a writable float64 array of shape"):
        batch.step(np.zeros((2, 8), np.float32), seeds, np.zeros(2, bool), wrong)


def test_final_obs_is_written_only_on_a_same_step_step():
    batch, seeds = _batch()
    b = Buffers.allocate(2)
    batch.reset(seeds, None, None, b)
    b.final_obs[:] = 7.0
    zeros = np.zeros((2, 8), np.float32)
    for _ in range(3):
        batch.step(zeros, seeds, np.zeros(2, bool), b)  # NEXT_STEP: final_obs not lent
    assert (b.final_obs == 7.0).all()
