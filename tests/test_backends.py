"""The parameter block and the worker's task executor, without processes."""

import warnings

import numpy as np

from escli.backends.base import PairTask, ParamBlock, RolloutConfig, RolloutWorker
from escli.noise import NoiseTable
from escli.spec import EnvSpec, PolicySpec


def test_a_new_block_holds_std_one_never_zero():
    """An unwritten block used to hold std 0, so a worker reading it before the first write
    (as at shutdown) computed 1/0 and 0·inf in the policy's folded first layer."""
    for block in (ParamBlock(10, 3), ParamBlock.create_shared(10, 3)):
        try:
            np.testing.assert_array_equal(block.std_o, 1.0)
            np.testing.assert_array_equal(block.theta_d, 0.0)
        finally:
            block.release(unlink=True)


def test_a_pair_task_records_both_members_when_both_are_flagged():
    cfg = RolloutConfig(EnvSpec(id="InvertedPendulum-v5"), PolicySpec(), 0.02, 0, 10_000,
                        noise_cache=False)
    noise = NoiseTable.local(0, 10_000)
    params = ParamBlock(_dim(cfg), 4)
    worker = RolloutWorker(cfg, noise, params)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning on an unwritten block
        both = worker.run(PairTask(5, (1, 2), (True, True), 20))
        plus = worker.run(PairTask(5, (1, 2), (True, False), 20))
        minus = worker.run(PairTask(5, (1, 2), (False, True), 20))
        none = worker.run(PairTask(5, (1, 2), (False, False), 20))
    assert both[:4] == plus[:4] == minus[:4] == none[:4]  # recording never changes an episode
    assert both.obs_count == both.len_pos + both.len_neg
    assert plus.obs_count == plus.len_pos and minus.obs_count == minus.len_neg
    np.testing.assert_allclose(both.obs_sum_o, plus.obs_sum_o + minus.obs_sum_o)
    assert none.obs_sum_o is None and none.obs_count == 0
    worker.close()


def _dim(cfg) -> int:
    import gymnasium as gym

    from escli.policies import make_policy

    env = gym.make(cfg.env.id)
    try:
        return make_policy(cfg.policy, env.observation_space, env.action_space).num_params
    finally:
        env.close()
