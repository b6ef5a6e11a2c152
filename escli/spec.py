"""The TOML job spec: frozen pydantic models mirroring the TOML tables.

pydantic v2 is used because it gives, for free, what a days-long run needs from its spec:
`extra="forbid"` turns a typo into an error instead of a silently ignored key, strict types stop
`"0.02"` from becoming a float behind the user's back, and every error carries the location
(`es.sigma`) so the message can name the file and the key. Models are frozen: a spec, once
loaded, is a value.
"""

from __future__ import annotations

import difflib
import json
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_origin

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from escli.errors import SpecError


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class EnvSpec(_Table):
    """`[env]`: which gymnasium environment to build, and how (Atari preprocessing)."""

    id: str = Field(description="environment; an unknown id is an error that lists close matches. "
                    "`module:Id` (gymnasium's syntax) imports `module` first, which registers `Id`: "
                    "the way to train on your own environment")
    kwargs: dict[str, Any] = Field(
        default_factory=dict, description="keyword arguments passed to `gymnasium.make`; for Atari "
        "they are applied on top of the raw-environment settings below and can replace them (a raw "
        "`frameskip` other than 1 is refused by `AtariPreprocessing` when `frame_skip` > 1)")
    frame_skip: int = Field(4, ge=1, description="Atari only: emulator frames per agent step; the "
                            "action is repeated for each of them")
    noop_max: int = Field(30, ge=0, description="Atari only: each reset is followed by 1 to "
                          "`noop_max` no-op frames, the number drawn at random (seeded by the reset "
                          "seed); 0 = none")
    direct: bool = Field(True, description="step the simulation directly instead of through "
                         "gymnasium's Python layer, where that was conformance-tested to give the "
                         "same episodes bit for bit: Table 1's v5 MuJoCo environments and "
                         "Humanoid-v5 (escli/envs/mujoco.py), and the Atari preprocessing "
                         "(escli/envs/atari.py); false = always gymnasium")
    module_dir: str = Field("", description="where the module of a `module:Id` id was found, "
                            "when it is not importable as it is: `es train` looks in the current "
                            "folder, then beside the job file, and records the folder here, so "
                            "`es resume`, `es evaluate` and every worker import it from there; "
                            "empty = the normal import path")

    @property
    def is_atari(self) -> bool:
        return self.id.startswith("ALE/")

    @property
    def frames_per_step(self) -> int:
        """Emulator frames per agent step: `frame_skip` for Atari, else 1."""
        return self.frame_skip if self.is_atari else 1


class PolicySpec(_Table):
    """`[policy]`: the network mapping normalised observations to actions."""

    kind: Literal["mlp", "cnn"] = Field(
        "mlp", description="network type. `mlp` needs a flat `Box` observation space. `cnn` needs "
        "stacked frames (C, H, W), i.e. an `ALE/` environment, and `action = \"categorical\"`")
    hidden: list[int] = Field(default_factory=lambda: [64, 64], description="mlp only: hidden "
                              "layer sizes; `[]` gives a linear policy")
    activation: Literal["tanh", "relu", "elu"] = Field("tanh", description="mlp only: "
                                                       "hidden-layer nonlinearity")
    action: Literal["continuous", "bins", "categorical"] = Field(
        "continuous", description="action head (see below)")
    bins: int = Field(10, ge=2, description="values per action dimension, for `action = \"bins\"`")
    action_noise_std: float = Field(0.0, ge=0.0, description="Gaussian noise added to the actions "
                                    "of perturbed training rollouts (never during evaluation); "
                                    "needs `action = \"continuous\"`")
    obs_clip: float = Field(5.0, ge=0.0, allow_inf_nan=False, description="mlp only: each "
                            "normalised observation is clipped to ±this (the reference's 5); 0 = "
                            "no clip (ARS)")
    obs_std_floor: float = Field(0.1, gt=0.0, allow_inf_nan=False, description="mlp only: "
                                 "observations are divided by max(std, this) (the reference's "
                                 "0.1, so a coordinate that barely moves is not blown up); ARS "
                                 "divides by the std itself, about a floor of 1e-7")
    network: Literal["a3c", "dqn"] = Field("a3c", description="cnn only: the network (below)")
    vbn: bool = Field(True, description="cnn only: virtual batch normalisation")
    vbn_batch: int = Field(128, ge=2, description="cnn only: observations in the VBN reference "
                           "batch")
    vbn_ref_prob: float = Field(0.01, gt=0.0, le=1.0, description="cnn only: probability that a "
                                "frame seen while the reference batch is collected is kept")

    @model_validator(mode="after")
    def _check(self) -> PolicySpec:
        if any(h < 1 for h in self.hidden):
            raise ValueError("hidden: every layer size must be >= 1")
        if self.action_noise_std > 0 and self.action != "continuous":
            raise ValueError("action_noise_std: action noise needs action = 'continuous'")
        if self.kind == "cnn" and self.action != "categorical":
            raise ValueError("action: kind = 'cnn' (Atari) needs action = 'categorical'")
        return self

    @property
    def needs_reference_batch(self) -> bool:
        return self.kind == "cnn" and self.vbn


CAP_MODES = ("env", "grow", "adaptive")


class ESSpec(_Table):
    """`[es]`: the strategy's hyperparameters (defaults: the paper's reference-code MuJoCo settings)."""

    population: int = Field(40, ge=1, description="antithetic pairs per iteration "
                            "(2 × `population` rollouts)")
    sigma: float = Field(0.02, gt=0.0, description="noise standard deviation σ")
    learning_rate: float = Field(0.01, gt=0.0, description="optimiser step size")
    optimizer: Literal["adam", "sgd"] = Field("adam", description="Adam (β₁ 0.9, β₂ 0.999, "
                                              "ε 1e-8), or SGD with heavy-ball momentum")
    momentum: float = Field(0.9, ge=0.0, lt=1.0, description="SGD momentum (ignored by Adam)")
    lr_decay_start: int = Field(0, ge=0, description="the learning rate decays after this many "
                                "updates: update i (from 0) steps with `learning_rate` × "
                                "0.5^((i − `lr_decay_start`) / `lr_half_life`) once i exceeds it. "
                                "A function of the update count alone, so resumes and worker "
                                "counts keep θ. 0 = never (the paper)")
    lr_half_life: float = Field(50.0, gt=0.0, description="updates over which a decaying "
                                "learning rate halves (with `lr_decay_start` > 0)")
    l2_coeff: float = Field(0.005, ge=0.0, description="weight decay: the optimiser minimises "
                            "−ĝ + `l2_coeff`·θ")
    fitness_shaping: Literal["centered_ranks", "none", "std"] = Field(
        "centered_ranks", description="rank all 2n returns jointly, scaled to [−0.5, 0.5] (the "
        "paper); `none`: the raw returns; `std`: the returns divided by their standard deviation "
        "over all 2n (ARS's σ_R, Mania et al. 2018)")
    reward_shift: float = Field(0.0, allow_inf_nan=False, description="subtracted from every "
                                "reward of a training rollout before the returns are ranked "
                                "(ARS's removal of the survival bonus: 1 for Hopper, Walker2d and "
                                "Ant, 5 for Humanoid); 0 = the paper. Evaluations and every logged "
                                "or printed return use the environment's own reward")
    top_directions: int = Field(0, ge=0, description="ARS's top directions (Mania et al. 2018, "
                                "V1-t/V2-t): the update uses only this many pairs, those with the "
                                "highest max(R⁺, R⁻) of their training returns (after "
                                "`reward_shift`; ties to the lower pair index), and the fitness "
                                "shaping and the gradient's 2n cover those pairs only; at most "
                                "`population`. Pairs with a non-finite return are left out first; "
                                "if fewer remain, all of them are used. 0 = the paper (every pair)")
    obs_norm_prob: float = Field(0.01, ge=0.0, le=1.0, description="probability that one "
                                 "training rollout adds its observations to the normalisation "
                                 "statistics; each rollout (both members of a pair) is drawn on its "
                                 "own, as the reference code's `calc_obstat_prob`")
    obs_norm_min: int = Field(0, ge=0, description="at least this many rollouts per iteration "
                              "record statistics: when the draws above flag fewer, more are chosen "
                              "at random from the iteration's stream. 0 = the reference's rule "
                              "alone")
    episode_cap: str | int = Field(
        "env", description="cap on training rollouts only; evaluations are never capped. `env`: "
        "the environment's own limit only (the reference's released configurations, "
        "`env_default`); `grow`: the reference code's `adaptive:T0,thr,ratio` rule with the three "
        "keys below (it never shrinks); `adaptive`: twice the previous iteration's mean rollout "
        "length (the first iteration uses the environment's own limit; it can shrink when rollouts "
        "get shorter); an integer: a fixed number of agent steps (the Atari jobs use 5000). The "
        "environment's own limit always applies as well")
    cap_initial: int = Field(1000, ge=1, description="`grow` only: the cap of the first iteration "
                             "(the reference's T0)")
    cap_threshold: float = Field(0.5, gt=0.0, le=1.0, description="`grow` only: when at least "
                                 "this fraction of an iteration's rollouts end exactly at the cap, "
                                 "the cap grows (the reference's thr)")
    cap_ratio: float = Field(2.0, gt=1.0, description="`grow` only: the factor it grows by, "
                             "rounded down to a whole step (the reference's ratio)")
    pair_seeds: Literal["independent", "shared"] = Field(
        "independent", description="reset seeds of a pair's two rollouts: `independent`, each its "
        "own, as the reference code; `shared`, both from the same seed (common random numbers, "
        "which lowers the variance of F(θ+σε) − F(θ−σε)). `es report` names which one each "
        "Table 1 row used")
    noise_table_size: int = Field(2**25, ge=1, description="float32 entries in the shared noise "
                                  "table (128 MiB by default)")
    noise_seed: int = Field(123, ge=0, description="seed of the noise table (separate from the "
                            "run seed)")
    noise_cache: bool = Field(True, description="keep the table in a memory-mapped cache file "
                              "(`$ESCLI_CACHE_DIR` or `~/.cache/escli`) so later runs map it at "
                              "once")

    @model_validator(mode="after")
    def _check(self) -> ESSpec:
        cap = self.episode_cap
        if cap not in CAP_MODES and not (isinstance(cap, int) and cap >= 1):
            raise ValueError(f"episode_cap: expected {', '.join(map(repr, CAP_MODES))} or a "
                             f"number of steps >= 1, got {cap!r}")
        if self.top_directions > self.population:
            raise ValueError(f"top_directions: at most population ({self.population}), got "
                             f"{self.top_directions}")
        return self


class BudgetSpec(_Table):
    """`[budget]`: when to stop; 0 means no limit. Training stops at the first limit reached."""

    timesteps: int = Field(0, ge=0, description="total agent steps (environment steps; for Atari "
                           "each is `frame_skip` frames), evaluation steps and the VBN "
                           "reference-batch collection included")
    iterations: int = Field(0, ge=0, description="total updates")
    wall_seconds: float = Field(0.0, ge=0.0, description="total wall-clock seconds, summed across "
                                "resumes")
    eval_return: float | None = Field(None, description="also stop after the first evaluation "
                                      "whose mean return (the environment's own reward) is at "
                                      "or above this; none by default. Not a budget of its own: "
                                      "one of the three above must also be set")
    eval_streak: int = Field(1, ge=1, description="with `eval_return`: stop only once this many "
                             "evaluations in a row are at or above it (1: the first such "
                             "evaluation), so one lucky evaluation does not end a run")

    @model_validator(mode="after")
    def _check(self) -> BudgetSpec:
        if not (self.timesteps or self.iterations or self.wall_seconds):
            raise ValueError("timesteps: set at least one of timesteps, iterations, wall_seconds")
        return self

    def held(self, evals: Sequence[float]) -> float | None:
        """The best score the evaluation means `evals` (in order) held for `eval_streak`
        evaluations in a row: the largest window minimum (the best evaluation for a streak of
        1); None with fewer evaluations than that."""
        k = self.eval_streak
        if len(evals) < k:
            return None
        return max(min(evals[i:i + k]) for i in range(len(evals) - k + 1))

    def spent(self, timesteps: int, iterations: int, seconds: float,
              best_eval: float | None) -> str | None:
        """Why a run with these totals is done (the first limit reached), or None: the one
        place the loop, `es status` and `es sweep` decide it. `best_eval`: the best evaluation
        mean held for `eval_streak` evaluations in a row so far (`held`; None: none yet)."""
        if self.timesteps and timesteps >= self.timesteps:
            return f"timesteps budget ({self.timesteps})"
        if self.iterations and iterations >= self.iterations:
            return f"iterations budget ({self.iterations})"
        if self.wall_seconds and seconds >= self.wall_seconds:
            return f"wall-clock budget ({self.wall_seconds:g} s)"
        if (self.eval_return is not None and best_eval is not None
                and best_eval >= self.eval_return):
            streak = f" in {self.eval_streak} evaluations in a row" if self.eval_streak > 1 else ""
            return f"evaluation return {best_eval:.1f} ≥ {self.eval_return:g}{streak}"
        return None


class WorkersSpec(_Table):
    """`[workers]`: how and where rollouts are run."""

    count: int = Field(0, ge=0, description="worker processes for `local`; 0 = every core this "
                       "process may use")
    backend: Literal["local", "serial", "ray"] = Field(
        "local", description="`local`: spawned worker processes; `serial`: in the main process, "
        "one rollout after another (ignores `count`); `ray`: rollout actors on a Ray cluster (needs "
        "`pip install 'escli[ray]'`; `count` 0 = one actor per CPU of the cluster)")
    address: str = Field("", description="`ray` only: the cluster to join (`auto`, "
                         "`ray://host:port`, `host:port`); empty starts a local Ray instance with "
                         "this machine's cores, on 127.0.0.1")
    dashboard: bool = Field(False, description="`ray` only: start Ray's dashboard (off unless "
                            "asked for)")
    task_timeout: float = Field(600.0, ge=0.0, description="seconds one task (a pair of rollouts, "
                                "or one evaluation episode) may run before its worker counts as "
                                "hung: it is killed and replaced, and the task runs again; 0 = no "
                                "limit. It must exceed the longest task, e.g. for Atari a full "
                                "evaluation episode (up to 27,000 agent steps with frame skip 4)")
    task_retries: int = Field(2, ge=0, description="times one task may lose its worker (crash or "
                              "hang) and be run again; one more and the run stops, since the "
                              "environment fails deterministically")
    batch: int = Field(0, ge=0, description="pairs (or evaluation episodes) per message to a "
                       "worker, so the master's cost per pair falls on a large cluster; θ is the "
                       "same whatever it is. 0 = chosen per call: on `ray`, enough for about 4 "
                       "messages per worker (load balance stays good when long and short "
                       "episodes mix); on `local` and `serial`, 1")
    aggregate: bool = Field(False, description="`ray` only: one aggregator actor per node, "
                            "which runs the master's batches on an actor per CPU of its node, "
                            "so the master's work grows with nodes, not workers (`count` is "
                            "then the cluster's CPUs); θ is the same")


class EvalSpec(_Table):
    """`[eval]`: evaluation of the unperturbed θ, without action noise and without the training
    cap, with the environment's own limit only."""

    every: int = Field(5, ge=0, description="evaluate after every update whose number is a "
                       "multiple of `every`; 0 = never")
    episodes: int = Field(5, ge=1, description="episodes per evaluation")
    initial: bool = Field(True, description="also evaluate θ₀ before the first update (row 0 of "
                          "`progress.csv`), so a level an untrained policy already reaches is "
                          "credited at the start of the curve")
    early: int = Field(0, ge=0, description="also evaluate after each of the first `early` "
                       "updates, so that early crossings of a score are resolved (a HalfCheetah "
                       "iteration is 80,000 steps)")

    def due(self, iteration: int) -> bool:
        """Whether the θ after `iteration` updates is evaluated."""
        if iteration == 0:
            return self.initial
        return iteration <= self.early or bool(self.every and iteration % self.every == 0)


class CheckpointSpec(_Table):
    """`[checkpoint]`: how often to write one and how many to keep."""

    every: int = Field(10, ge=1, description="write a periodic checkpoint after every update "
                       "whose number is a multiple of `every`")
    keep: int = Field(3, ge=1, description="periodic checkpoints to keep; older ones are deleted. "
                      "Between them the newest state is kept too (written once the time since "
                      "the last write is 50 times that write's cost), so a crash loses at most "
                      "the iteration in flight")


class LogSpec(_Table):
    """`[log]`: what a run writes besides progress.csv."""

    tensorboard: bool = Field(False, description="also write TensorBoard event files into "
                              "`RUN_DIR/tensorboard/` (the `tensorboard` extra: `pip install "
                              "'escli[tensorboard]'`); `es train --tensorboard` sets it")


class JobSpec(_Table):
    """A whole job file: the top-level keys, then one table per section."""

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", description="run name, the results "
                      "subdirectory: runs go to `OUT/<name>/seed-<seed>/`")
    seed: int = Field(0, ge=0, description="run seed: θ₀, the noise indices, the reset seeds, the "
                      "observation-statistics draws, the evaluation seeds, the VBN reference batch")
    numerics: Literal["portable", "native"] = Field(
        "portable", description="which float32 kernels compute θ: `portable`, the same bits on "
        "every x86-64 CPU with AVX2 (OpenBLAS's Haswell kernels, numpy's loops capped at AVX2, "
        "one BLAS thread; escli/numerics.py); `native`, this CPU's fastest kernels, so θ depends "
        "on the CPU model. A run's job.toml without this key predates it and is native. Where "
        "portable cannot be had (another architecture, a preset OPENBLAS_CORETYPE), `es train` "
        "says so in one line and trains native")
    env: EnvSpec = Field(description="which environment to train on (required)")
    policy: PolicySpec = Field(PolicySpec(), description="the policy network and its action head")
    es: ESSpec = Field(ESSpec(), description="the strategy's hyperparameters")
    budget: BudgetSpec = Field(description="when training stops (required, with at least one "
                               "limit)")
    workers: WorkersSpec = Field(WorkersSpec(), description="how and where rollouts run")
    eval: EvalSpec = Field(EvalSpec(), description="when θ is evaluated, and on how many episodes")
    checkpoint: CheckpointSpec = Field(CheckpointSpec(), description="how often checkpoints are "
                                       "written and how many are kept")
    log: LogSpec = Field(LogSpec(), description="what else a run writes (TensorBoard)")


def load_spec(path: Path, overrides: Sequence[str] = ()) -> JobSpec:
    """Read, override and validate a job file; every failure is a one-line `SpecError`."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: no such job file")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: TOML syntax error: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SpecError(f"{path}: cannot read job file: {e}") from None
    for item in overrides:
        apply_override(raw, item, source=path)
    return validate(raw, source=path)


def validate(raw: dict[str, Any], source: Path | str) -> JobSpec:
    """Build a `JobSpec` from parsed TOML, naming `source` and the key in any error."""
    try:
        return JobSpec.model_validate(raw)
    except ValidationError as e:
        raise SpecError(f"{source}: {_describe(e.errors()[0])}") from None


_UNION_TAGS = {"str", "int", "float", "bool"}
_MISSING_HINTS = {
    "env": " (an [env] table with id, e.g. id = \"Hopper-v5\")",
    "env.id": " (a gymnasium id, e.g. id = \"Hopper-v5\")",
    "budget": " (a [budget] table with timesteps, iterations or wall_seconds, e.g. "
              "timesteps = 1_000_000)",
    "name": " (the run's name, e.g. name = \"hopper\"; runs go to OUT/<name>/seed-<seed>/)",
}


def _describe(err: Mapping[str, Any]) -> str:
    # drop pydantic's union-member tags (`str`, `literal[...]`) so the location is a TOML key
    loc = [str(p) for p in err["loc"] if not (isinstance(p, str) and (p in _UNION_TAGS or "[" in p))]
    key = ".".join(loc)
    if err["type"] == "extra_forbidden":
        hint = _closest(loc)
        return f"unknown key '{key}'" + (f" (did you mean '{hint}'?)" if hint else "")
    if err["type"] == "missing":
        return f"missing required key '{key}'" + _MISSING_HINTS.get(key, "")
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "value_error" and ": " in msg:
        sub, msg = msg.split(": ", 1)  # a model validator names its own key
        key = ".".join([*loc, sub])
        return f"{key}: {msg}"
    shown = err.get("input")
    got = f" (got {shown!r})" if shown is not None and not isinstance(shown, dict) else ""
    return f"{key}: {msg}{got}" if key else msg


def _closest(loc: list[str]) -> str | None:
    """The valid key nearest to the unknown last element of `loc`, as a dotted path."""
    model: type[BaseModel] = JobSpec
    for part in loc[:-1]:
        field = model.model_fields.get(part)
        if field is None or not isinstance(field.annotation, type):
            return None
        model = field.annotation
    match = difflib.get_close_matches(loc[-1], list(model.model_fields), n=1, cutoff=0.5)
    return ".".join([*loc[:-1], match[0]]) if match else None


def apply_override(raw: dict[str, Any], item: str, source: Path | str = "--set",
                   flag: str = "--set") -> None:
    """Apply one `--set table.key=value` to parsed TOML in place.

    The value is parsed as a TOML value (`0.05`, `true`, `[32, 32]`, `"x"`); a bare word that is
    not valid TOML is taken as a string, so `--set env.id=Swimmer-v5` works unquoted.
    """
    key, sep, text = item.partition("=")
    if not sep or not key.strip():
        raise SpecError(f"{flag} {item!r}: expected KEY=VALUE, e.g. es.sigma=0.05")
    parts = key.strip().split(".")
    _check_override_key(parts, item, flag)
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        if not text.strip() or any(c in text for c in "[]{}\"'="):
            raise SpecError(f"{flag} {item!r}: cannot parse value {text!r} as TOML") from None
        value = text.strip()
    _set(raw, parts, value, source)


def _set(raw: dict[str, Any], parts: list[str], value: Any, source: Path | str) -> None:
    table = raw
    for part in parts[:-1]:
        table = table.setdefault(part, {})
        if not isinstance(table, dict):
            raise SpecError(f"{source}: '{part}' is not a table, cannot set {'.'.join(parts)}")
    table[parts[-1]] = value


def _check_override_key(parts: list[str], item: str, flag: str = "--set") -> None:
    model: type[BaseModel] = JobSpec
    for depth, part in enumerate(parts):
        if part not in model.model_fields:
            hint = _closest(parts[: depth + 1])
            extra = f" (did you mean '{hint}'?)" if hint else ""
            raise SpecError(f"{flag} {item!r}: unknown key '{'.'.join(parts[: depth + 1])}'{extra}")
        annotation = model.model_fields[part].annotation
        if depth < len(parts) - 1:
            if not (isinstance(annotation, type) and issubclass(annotation, BaseModel)):
                if get_origin(annotation) is dict:
                    return  # env.kwargs.<anything>
                raise SpecError(f"{flag} {item!r}: '{'.'.join(parts[: depth + 1])}' is not a table")
            model = annotation


# What a resumed run may change freely: when it stops, where and how its rollouts run, what is
# evaluated and kept. None of it shapes θ (docs/architecture.md, Determinism); every other key
# does, and `es resume` refuses a change to it unless told to accept it.
FREE_TABLES = ("budget", "workers", "eval", "checkpoint", "log")
FREE_KEYS = ("es.noise_cache",  # the cached table holds the same numbers as a computed one
             "env.module_dir",  # where the same module is found: a moved folder
             "name")  # the run's label (its folder when trained; nothing is drawn from it)


@dataclass(frozen=True)
class Change:
    """One key whose value differs between two specs."""

    key: str  # dotted, e.g. "es.sigma"
    old: Any
    new: Any

    @property
    def shapes_theta(self) -> bool:
        return not (self.key.split(".")[0] in FREE_TABLES or self.key in FREE_KEYS)

    def __str__(self) -> str:
        return f"{self.key}: {json.dumps(self.old)} → {json.dumps(self.new)}"


def _flat(raw: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if isinstance(value, Mapping):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def spec_changes(old: JobSpec, new: JobSpec) -> list[Change]:
    """Every key whose value differs from `old` to `new`, in the spec's key order."""
    a, b = _flat(old.model_dump(mode="json")), _flat(new.model_dump(mode="json"))
    return [Change(k, a.get(k), b.get(k)) for k in dict.fromkeys([*a, *b]) if a.get(k) != b.get(k)]


def to_toml(spec: JobSpec) -> str:
    """The fully resolved spec as TOML text (every key, defaults included, but for a key whose
    value is None: TOML has no null, and a missing key reads back as that default)."""
    return tomli_w.dumps(spec.model_dump(mode="json", exclude_none=True))


def from_toml(text: str, source: Path | str) -> JobSpec:
    """Parse a resolved spec (a run's `job.toml` or a checkpoint's copy). One without a
    `numerics` key was written before the key existed, by a run trained natively."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{source}: TOML syntax error: {e}") from None
    raw.setdefault("numerics", "native")
    return validate(raw, source)


def override(spec: JobSpec, changes: Mapping[str, Any] | Sequence[str],
             source: Path | str = "command line", flag: str = "--set") -> JobSpec:
    """The one way to change a loaded spec: `changes` as dotted keys and values
    ({"budget.timesteps": 10**6, "seed": 3}) or as `--set` items ("es.sigma=0.05"), applied
    to the resolved spec exactly as `load_spec` applies `--set` to a job file, then validated
    again."""
    raw = spec.model_dump(mode="python")
    if isinstance(changes, Mapping):
        for key, value in changes.items():
            parts = key.split(".")
            _check_override_key(parts, f"{key}={value!r}")
            _set(raw, parts, value, source)
    else:
        for item in changes:
            apply_override(raw, item, source, flag)
    return validate(raw, source)
