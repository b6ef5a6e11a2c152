"""The stop rules of experiments/humanoid_judging.py, on hand-computed evaluations."""

from experiments.humanoid_judging import stop_at


def test_a_streak_of_k_stops_after_the_kth_evaluation_in_a_row_at_the_level():
    means = [5_000, 6_100, 5_900, 6_000, 6_500, 6_200, 3_000]
    evals = [{"mean": m} for m in means]
    assert stop_at(evals, 1) == 1  # 6,100
    assert stop_at(evals, 2) == 4  # 6,000 then 6,500
    assert stop_at(evals, 3) == 5
    assert stop_at(evals, 4) is None
    assert stop_at([], 1) is None


def test_a_share_rule_also_asks_for_episodes_at_the_time_limit():
    evals = [{"mean": 6_500, "share": 0.8}, {"mean": 6_100, "share": 0.95},
             {"mean": 5_900, "share": 0.99}]
    assert stop_at(evals, 1, 0.9) == 1 and stop_at(evals, 1) == 0
    assert stop_at(evals, 2, 0.9) is None
