"""Per-iteration costs that decide how ES scales, measured here, and the model they give for
100, 1,440 and 10,000 workers; writes docs/scaling.md and docs/scaling.png.

Measured on this machine: θ broadcast (`ray.put`), the master's CPU per task on the local
backend and on a real multi-node Ray cluster (`ray.cluster_utils.Cluster`: three raylets, 12
actors on 2 cores, tasks of one environment step, so the rollout itself is negligible and the
master's share is what is measured), one task per message, 16 per message and through node
aggregators, the update (gradient + Adam) and one Humanoid-v5 environment step. The master's
CPU is its process time during the call minus what it spends idle over the same wall time
(Ray's driver threads: heartbeats, gRPC), measured just before.

    python -m benchmarks.cluster_costs [--smoke]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from benchmarks._common import RESULTS, machine, save, timed
from escli.backends import RolloutConfig, make_backend
from escli.backends.scheduler import batch_size
from escli.envs import make_rollout_env
from escli.es import estimate_gradient
from escli.noise import NoiseTable
from escli.optim import OptState, adam
from escli.policies import make_policy
from escli.spec import EnvSpec, PolicySpec, WorkersSpec

DOC = Path(__file__).resolve().parents[1] / "docs" / "scaling.md"
BATCH = 16  # tasks per message in the batched measurement
CORES_PER_NODE = 18  # the paper's cluster: 1,440 cores on 80 machines
PAIRS = 5_000  # the reference's Humanoid iteration: 10,000 episodes per batch


def per_task_seconds(backend_name: str, cfg, dim, obs_dim, tasks: int, workers: int = 2,
                     batch: int = 1, aggregate: bool = False) -> tuple[float, float]:
    """(wall seconds, master CPU seconds) per task; the CPU time is what the master pays in
    series for every task, whatever the number of workers."""
    spec = WorkersSpec(backend=backend_name, count=workers, batch=batch, aggregate=aggregate,
                       task_timeout=0.0)
    with make_backend(spec, cfg, dim, obs_dim) as b:
        theta, mean, std = np.zeros(dim, np.float32), np.zeros(obs_dim), np.ones(obs_dim)
        b.run_eval(theta, mean, std, np.arange(20), max_steps=1)  # warm up
        idle = idle_cpu_rate()
        t0, c0 = time.perf_counter(), time.process_time()
        b.run_eval(theta, mean, std, np.arange(tasks), max_steps=1)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        return wall / tasks, max(cpu - idle * wall, 0.0) / tasks


def idle_cpu_rate(seconds: float = 2.0) -> float:
    """CPU seconds per second this process spends while idle (Ray's driver threads: heartbeats,
    gRPC), subtracted so that what remains is the CPU the tasks cost."""
    t0, c0 = time.perf_counter(), time.process_time()
    time.sleep(seconds)
    return (time.process_time() - c0) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description="costs that decide scaling, and a model")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes; writes nothing")
    args = ap.parse_args()
    tasks = 2000 if not args.smoke else 50
    env, limit = make_rollout_env(EnvSpec(id="Humanoid-v5"))
    policy = make_policy(PolicySpec(), env.observation_space, env.action_space)
    dim, obs_dim = policy.num_params, policy.obs_dim
    policy.bind(policy.init_theta(np.random.default_rng(0)))
    obs, _ = env.reset(seed=0)
    act = policy.act(obs)
    step_s = timed(lambda: env.step(act), 200)
    cfg = RolloutConfig(EnvSpec(id="Humanoid-v5"), PolicySpec(), 0.02, 123, 2**22, None, False)
    wall, cpu = per_task_seconds("local", cfg, dim, obs_dim, tasks)
    costs = {"Humanoid-v5 env step (1 core)": step_s, "task round trip (wall), local": wall,
             "master CPU per task, local": cpu}
    import ray
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 4,
                                                            "include_dashboard": False})
    for _ in range(2):
        cluster.add_node(num_cpus=4)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, log_to_driver=False)
    try:
        actors = 12 if not args.smoke else 3
        for k in (1, BATCH):
            wall, cpu = per_task_seconds("ray", cfg, dim, obs_dim, tasks, actors, k)
            costs[f"task round trip (wall), Ray, {k} per message"] = wall
            costs[f"master CPU per task, Ray, {k} per message"] = cpu
        wall, cpu = per_task_seconds("ray", cfg, dim, obs_dim, tasks, 0, 0, aggregate=True)
        costs["task round trip (wall), Ray, node aggregators"] = wall
        costs["master CPU per task, Ray, node aggregators"] = cpu
        for d in (dim, 1_700_000):
            theta = np.zeros(d, np.float32)
            costs[f"ray.put of θ, {d:,} floats"] = timed(lambda t=theta: ray.put(t), 20)
    finally:
        ray.shutdown()
        cluster.shutdown()
    noise = NoiseTable.local(123, 2**24 if not args.smoke else 2**20)
    pops = (1_440, 10_000) if not args.smoke else (10,)
    for n in pops:
        idx = noise.sample_index(np.random.default_rng(0), dim, n)
        w = np.ones(n, np.float32)
        costs[f"update, {n:,} pairs x {dim:,} params"] = timed(
            lambda idx=idx, w=w: adam(OptState.zeros(dim), estimate_gradient(w, idx, noise, dim),
                                      0.01), 3)
    rows = [{"cost": k, "ms": f"{v * 1e3:.3f}"} for k, v in costs.items()]
    for r in rows:
        print(f"{r['cost']:45} {r['ms']:>10} ms")
    cost = cost_of(costs, dim, pops[0])
    costs["master CPU per message, fixed part (fit), Ray"] = cost.fixed
    costs["master CPU per pair inside a message (fit), Ray"] = cost.per_pair
    model = [cost.row(w) for w in (100, 1_440, 10_000)]
    for m in model:
        print(m)
    save("cluster_costs", "python -m benchmarks.cluster_costs", rows + model,
         "share of an iteration inside rollouts at 1,440 workers (model, node aggregators)",
         float(model[1]["inside rollouts, node aggregators"].rstrip("%")) / 100, args.smoke)
    if not args.smoke:
        write_doc(costs, model, dim)
        plot_figure1(cost)


def cost_of(costs: dict[str, float], dim: int, update_pairs: int, pairs: int = PAIRS) -> Cost:
    """The model from measured `costs` (seconds, named as `main` measures them, for a policy
    of `dim` parameters and an update measured on `update_pairs` pairs), for iterations of
    `pairs` pairs. The master's CPU per message is a + b·k for k tasks: `fixed` a and
    `per_pair` b are fitted from the 1- and BATCH-per-message measurements."""
    one, many = (costs[f"master CPU per task, Ray, {k} per message"] for k in (1, BATCH))
    per_pair = max((BATCH * many - one) / (BATCH - 1), 0.0)
    return Cost(costs["Humanoid-v5 env step (1 core)"], max(one - per_pair, 0.0), per_pair, one,
                costs[f"update, {update_pairs:,} pairs x {dim:,} params"] / update_pairs,
                costs[f"ray.put of θ, {dim:,} floats"],
                costs["master CPU per task, Ray, node aggregators"], pairs)


def recorded_cost(pairs: int = PAIRS, dim: int | None = None) -> Cost:
    """The model from the last recorded run (benchmarks/results/cluster_costs.json), for
    iterations of `pairs` pairs; `dim`: a policy of that many parameters, its update and
    broadcast scaled from the measured 64-64 MLP's in proportion (both are linear in it)."""
    record = json.loads((RESULTS / "cluster_costs.json").read_text(encoding="utf-8"))
    costs = {r["cost"]: float(r["ms"]) / 1e3 for r in record["rows"] if "cost" in r}
    measured = int(next(k for k in costs if k.startswith("ray.put of θ")).split()[3]
                   .replace(",", ""))
    cost = cost_of(costs, measured, 1_440, pairs)
    if dim is not None:
        cost.update_per_pair *= dim / measured
        cost.put *= dim / measured
    return cost


class Cost:
    """The model of one Humanoid iteration of `PAIRS` pairs (at least one per worker) on W
    workers: the busiest worker's pairs (2 full 1,000-step episodes each, on one core) plus
    what the master does in series: its CPU per message and per pair, the update, the
    broadcast. A message's latency overlaps with other messages and is left out."""

    def __init__(self, step_s, fixed, per_pair, unbatched, update_per_pair, put, aggregated,
                 pairs: int = PAIRS):
        self.step_s, self.fixed, self.per_pair, self.unbatched = step_s, fixed, per_pair, unbatched
        self.update_per_pair, self.put, self.aggregated = update_per_pair, put, aggregated
        self.pairs = pairs

    def parts(self, workers: int, batched: bool = True, aggregate: bool = False) -> dict:
        pairs = max(self.pairs, workers)
        rollouts = -(-pairs // workers) * 2 * 1000 * self.step_s
        if aggregate:  # the master talks to one aggregator per node of CORES_PER_NODE
            nodes = -(-workers // CORES_PER_NODE)
            k = batch_size(pairs, nodes, 0, auto_batches=True)
            master = -(-pairs // k) * self.fixed + pairs * self.aggregated
        else:
            k = batch_size(pairs, workers, 0, auto_batches=True) if batched else 1
            master = (-(-pairs // k) * self.fixed + pairs * self.per_pair if batched
                      else pairs * self.unbatched)
        return {"pairs": pairs, "batch": k, "rollouts": rollouts, "master": master,
                "update": pairs * self.update_per_pair, "broadcast": self.put}

    def speed_up(self, workers: int, batched: bool = True, aggregate: bool = False) -> float:
        """One worker's time for the iteration's pairs over W workers' time."""
        p = self.parts(workers, batched, aggregate)
        serial = p["pairs"] * 2 * 1000 * self.step_s
        return serial / (p["rollouts"] + p["master"] + p["update"] + p["broadcast"])

    def row(self, workers: int) -> dict:
        p, u = self.parts(workers), self.parts(workers, batched=False)
        a = self.parts(workers, aggregate=True)
        total = p["rollouts"] + p["master"] + p["update"] + p["broadcast"]
        total_u = u["rollouts"] + u["master"] + u["update"] + u["broadcast"]
        total_a = a["rollouts"] + a["master"] + a["update"] + a["broadcast"]
        return {"workers": workers, "pairs": p["pairs"], "batch": p["batch"],
                "rollouts s": f"{p['rollouts']:.3f}", "master s": f"{p['master']:.3f}",
                "update s": f"{p['update']:.3f}", "broadcast s": f"{p['broadcast']:.4f}",
                "inside rollouts": f"{p['rollouts'] / total:.0%}",
                "inside rollouts, unbatched": f"{u['rollouts'] / total_u:.0%}",
                "inside rollouts, node aggregators": f"{a['rollouts'] / total_a:.0%}",
                "speed-up": f"{self.speed_up(workers):,.0f}"}


def plot_figure1(cost: Cost) -> None:
    """Speed-up against cores, as the paper's Figure 1 plots it: the model, batched and not,
    beside the linear speed-up the paper reports from 18 to 1,440 cores."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = np.unique(np.geomspace(1, 10_000, 60).astype(int))
    fig, ax = plt.subplots(figsize=(6.5, 4.5), dpi=110)
    ax.plot([18, 1440], [18, 1440], color="tab:red", lw=2.5, alpha=0.6,
            label="paper, Figure 1: linear speed-up, 18 to 1,440 cores (as the paper reports it)")
    ax.plot(w, [cost.speed_up(x) for x in w], color="black", label="es model, batched (batch = 0)")
    ax.plot(w, [cost.speed_up(x, batched=False) for x in w], color="gray", ls="--",
            label="es model, one pair per message")
    ax.plot(w, [cost.speed_up(x, aggregate=True) for x in w], color="tab:blue",
            label=f"es model, node aggregators ({CORES_PER_NODE} cores per node)")
    ax.plot(w, w, color="gray", lw=0.5, ls=":", label="linear")
    ax.set(xscale="log", yscale="log", xlabel="workers (CPU cores)", ylabel="speed-up over 1 worker",
           title=f"Humanoid-v5, {PAIRS:,} pairs per iteration: modelled from measured costs")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(DOC.with_suffix(".png"))
    plt.close(fig)


def write_doc(costs: dict, model: list[dict], dim: int) -> None:
    m = machine()
    at = {r["workers"]: r for r in model}
    lines = [
        "# Scaling on paper", "",
        f"Generated by `python -m benchmarks.cluster_costs` on {m['date']} ({m['cores']} cores, "
        f"{m['cpu']}). The costs are measured on this machine, the Ray ones on a real "
        "multi-node cluster of three raylets (`ray.cluster_utils.Cluster`) with 12 actors; the "
        "model applies them to large clusters, which have not been run.", "",
        "## Measured costs", "",
        "| cost | ms |", "|---|---|",
        *[f"| {k} | {v * 1e3:.3f} |" for k, v in costs.items()], "",
        f"Humanoid-v5's 64-64 MLP has {dim:,} parameters. The master's CPU per message is fitted "
        f"as a fixed part plus a part per pair from the 1- and {BATCH}-per-message measurements.",
        "",
        "## Model: one Humanoid iteration", "",
        f"{PAIRS:,} pairs per iteration (the reference code's 10,000 episodes; at least one pair "
        "per worker), sent with `workers.batch = 0` (about 4 messages per worker). An iteration "
        "takes the busiest worker's pairs (two full 1,000-step episodes each) plus what the "
        "master does in series: its CPU for each message and each pair, the update, one "
        "broadcast of θ.", "",
        "| workers | pairs | batch | rollouts s | master s | update s | broadcast s | inside "
        "rollouts | inside, unbatched | inside, node aggregators | speed-up |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *[f"| {r['workers']:,} | {r['pairs']:,} | {r['batch']} | {r['rollouts s']} | "
          f"{r['master s']} | {r['update s']} | {r['broadcast s']} | {r['inside rollouts']} | "
          f"{r['inside rollouts, unbatched']} | {r['inside rollouts, node aggregators']} | "
          f"{r['speed-up']} |" for r in model], "",
        "![speed-up against cores](scaling.png)", "",
        "## Against the paper's Figure 1", "",
        "The paper reports linear speed-up from 18 to 1,440 cores (Humanoid to a score of 6,000 "
        "in about 10 minutes on 1,440); its figure's points are not in the text, so the figure "
        "above draws that claim as a line. Batching takes the master's cost per pair from the "
        "unbatched per-task cost down to the fitted per-pair part wherever there are several "
        f"pairs per worker (at 100 workers: {at[100]['inside rollouts, unbatched']} → "
        f"{at[100]['inside rollouts']} of an iteration inside rollouts). At 1,440 workers the "
        f"reference's {PAIRS:,} pairs are only about 3.5 per worker, so the automatic batch is "
        f"{at[1440]['batch']} and batching cannot help much: the model gives "
        f"{at[1440]['inside rollouts']} inside rollouts, short of the 90 % target. What is left "
        "is the master's work per worker, which `workers.aggregate = true` removes: one "
        "aggregator actor per node takes the master's batches for its node, runs them on the "
        "node's actors with the same scheduler, and answers with the node's results, so the "
        "master's messages grow with nodes, not workers. Its measured master CPU per pair "
        f"(above, on the three-raylet cluster) in the model with {CORES_PER_NODE} cores per "
        f"node, as the paper's cluster: {at[1440]['inside rollouts, node aggregators']} inside "
        f"rollouts at 1,440 workers, {at[10_000]['inside rollouts, node aggregators']} at "
        "10,000.", "",
    ]
    DOC.parent.mkdir(exist_ok=True)
    DOC.write_text("\n".join(lines))
    print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
