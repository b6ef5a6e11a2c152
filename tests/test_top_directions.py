"""es.top_directions (ARS's V1-t/V2-t) end to end: real Hopper runs on real worker processes.
The selection itself is tested against hand-computed answers in test_es.py."""

from conftest import small_spec
from test_train import assert_same_run, final

from escli.training import run_dir_for, start_run


def test_top_directions_keep_theta_across_workers_and_move_it(tmp_path, reporter):
    """The best 2 of 6 pairs: the same θ with 1 and 2 local workers, and not the paper's θ."""
    runs = {}
    for name, top, workers in [("plain", 0, 1), ("w1", 2, 1), ("w2", 2, 2)]:
        spec = small_spec(es={"top_directions": top}, workers={"count": workers},
                          budget={"iterations": 3}, eval={"every": 0, "initial": False})
        start_run(spec, tmp_path / name, reporter)
        runs[name] = final(run_dir_for(spec, tmp_path / name))
    assert runs["w1"][0].state.obstat.count > 1  # statistics were gathered, so they are compared
    assert_same_run(runs["w1"], runs["w2"])
    assert runs["plain"][0].state.theta_d.tobytes() != runs["w1"][0].state.theta_d.tobytes()
