"""es against what users pick instead (issue 61), on the same 2 cores: Stable-Baselines3's PPO and
SAC with rl-baselines3-zoo's tuned hyperparameters, and EvoTorch's PGPE with ClipUp.

    run       train one method on one env and seed for a wall-clock budget, saving its policy at
              fixed shares of the budget with its own training seconds and timesteps
    judge     evaluate every saved policy of every method with one episode loop, on seeds no
              method trained on, into benchmarks/results/peers.json
    report    figures and the table of hours and timesteps to each level, from peers.json
    plan      the recorded runs, in order, resumable

The peers live in their own environment (benchmarks/peers/requirements.txt, README.md there);
every module here imports torch, Stable-Baselines3 and EvoTorch only inside the functions that
use them, so the project's own environment imports them all (tests/test_peers_harness.py).
"""
