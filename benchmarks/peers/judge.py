"""The judge: every saved policy of every method, evaluated with the same code, appended to
benchmarks/results/peers.json.

    python -m benchmarks.peers.judge DIR [--results FILE] [--partial]

DIR is a runs root (`run --out`) or one run directory. Each snapshot runs the episodes of
common.EVAL_SEEDS (10,000 to 10,009, which no method trained on) in one loop, `episode`:
`env.reset(seed=s)`, then the policy's deterministic action each step until the environment
ends the episode (MuJoCo v5: 1,000 steps; Pong: the game, or 108,000 frames), the environment's
own reward summed. The environment is gymnasium's -v5 id for every method; what differs is only
how a method's policy reads it, as it did in training (SB3's VecNormalize statistics or Atari
preprocessing, es's and EvoTorch's observation normalisation inside their policies). A point
already in the results file (its run's id and snapshot) is not evaluated again, so the judge
can be rerun as runs finish; only finished runs (done.json) are judged unless `--partial`.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.peers.common import (
    ENVS,
    EVAL_SEEDS,
    RESULTS,
    is_done,
    read_json,
    snapshots,
    utc_now,
    write_json,
)


def episode(env, act: Callable, seed: int, begin: Callable | None = None) -> tuple[float, int]:
    """One episode from `env.reset(seed=seed)`: its return and length in agent steps."""
    if begin is not None:
        begin()
    obs, _ = env.reset(seed=seed)
    ret, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, _ = env.step(act(obs))
        ret += float(reward)
        steps += 1
        if terminated or truncated:
            return ret, steps


def make_point(info: dict, snap: dict, returns: list[float], lengths: list[int],
               judge_cpu: str, judged: str, seeds: tuple[int, ...] = EVAL_SEEDS) -> dict:
    """One evaluated point of peers.json. `cpu` is the CPU the policy was trained on (the one
    its wall time was measured on); `judge_cpu` the one that evaluated it."""
    mean = statistics.fmean(returns)
    return {
        "method": info["method"], "env": info["env"], "env_id": info["env_id"],
        "seed": info["seed"], "run_id": info["run_id"], "budget_hours": info["hours"],
        "snapshot": snap["index"], "train_seconds": snap["train_seconds"],
        "train_hours": snap["train_seconds"] / 3600, "timesteps": snap["timesteps"],
        "frames": snap["frames"], "episodes": len(returns), "eval_seeds": list(seeds),
        "return_mean": mean, "return_std": math.sqrt(statistics.fmean((r - mean) ** 2 for r in returns)),
        "return_min": min(returns), "return_max": max(returns),
        "returns": returns, "lengths": lengths,
        "cpu": info["machine"]["cpu"], "judge_cpu": judge_cpu, "judged": judged,
        "versions": info.get("versions", {}),
    }


def load_results(path: Path) -> dict:
    if Path(path).is_file():
        return read_json(path)
    return {"name": "peers", "about": "python -m benchmarks.peers.judge: one point per saved "
            "policy (benchmarks/peers/README.md)", "points": []}


def judged_keys(results: dict) -> set[tuple[str, int]]:
    return {(p["run_id"], p["snapshot"]) for p in results["points"]}


def find_runs(root: Path) -> list[Path]:
    root = Path(root)
    if (root / "run.json").is_file():
        return [root]
    return sorted(p.parent for p in root.rglob("run.json"))


def load_policy(rd: Path, info: dict, snap: dict):
    """(env, act, begin_episode) of one snapshot, by its method's own loader."""
    method, env = info["method"], info["env"]
    if method == "es":
        from benchmarks.peers import method_es
        return method_es.load_policy(rd, env, snap)
    if method in ("ppo", "sac"):
        from benchmarks.peers import method_sb3
        return method_sb3.load_policy(rd, method, env, snap)
    from benchmarks.peers import method_evotorch
    return method_evotorch.load_policy(rd, env, snap)


def evaluate(rd: Path, info: dict, snap: dict) -> tuple[list[float], list[int]]:
    env, act, begin = load_policy(rd, info, snap)
    try:
        eps = [episode(env, act, s, begin) for s in EVAL_SEEDS]
    finally:
        env.close()
    return [r for r, _ in eps], [n for _, n in eps]


def judge(root: Path, results_path: Path, partial: bool = False) -> list[dict]:
    from escli.numerics import cpu_model

    try:
        import torch
        torch.set_num_threads(1)
    except ImportError:  # es alone needs no torch
        pass
    results = load_results(results_path)
    done, new = judged_keys(results), []
    for rd in find_runs(root):
        info = read_json(rd / "run.json")
        if not (partial or is_done(rd)):
            print(f"{rd}: not finished (no done.json), skipped; --partial judges it", flush=True)
            continue
        for snap in snapshots(rd):
            if (info["run_id"], snap["index"]) in done:
                continue
            returns, lengths = evaluate(rd, info, snap)
            point = make_point(info, snap, returns, lengths, cpu_model(), utc_now())
            results["points"].append(point)
            write_json(results_path, results)  # after each point: an interrupted judge loses one
            new.append(point)
            print(line(point), flush=True)
    return new


def line(p: dict[str, Any]) -> str:
    return (f"{p['method']:8s} {ENVS[p['env']].env_id:12s} seed {p['seed']}  snapshot "
            f"{p['snapshot']:2d}  {p['train_hours']:.3f} h  {p['timesteps']:>11,} timesteps  "
            f"return {p['return_mean']:9.1f} ± {p['return_std']:.1f}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.peers.judge", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", type=Path, help="a runs root (run --out) or one run directory")
    ap.add_argument("--results", type=Path, default=RESULTS,
                    help="the file points are appended to (default: benchmarks/results/peers.json)")
    ap.add_argument("--partial", action="store_true", help="also judge runs without done.json")
    args = ap.parse_args(argv)
    new = judge(args.dir, args.results, args.partial)
    print(f"judged {len(new)} new points into {args.results}")
    print(json.dumps({"points": len(load_results(args.results)["points"])}))


if __name__ == "__main__":
    main()
