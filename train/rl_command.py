"""``glocal train`` (PPO over glocal_v0: SB3, :mod:`train.rl`, or ``--backend rllib``,
:mod:`train.marl.rllib` on Ray) and ``glocal evaluate --policy PATH``.

``glocal evaluate`` is a shortcut for ``glocal experiment --approaches glocal minmax-auction PATH``
on one cell (default n=100, m=10, 3 failures, 30 reps): same runner, seeds and statistics.
Lists are space-separated, as in ``glocal experiment`` (``--tasks 50 100 150``); ``--net-arch 64,64``
is one value (an architecture).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from train.rl import TrainConfig, parse_ints


def _ints(text: str) -> tuple[int, ...]:
    try:
        values = parse_ints(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if not values:
        raise argparse.ArgumentTypeError(f"expected at least one integer, got {text!r}")
    return values


def _runners(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an int >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an int >= 0, got {value}")
    return value


BACKENDS = ("sb3", "rllib")
#: RLlib's defaults where they differ from SB3's (the rllib backend's own RllibConfig defaults)
_RLLIB_DEFAULTS = {"steps": 100_000, "tasks": (100,), "planners": ("greedy",), "batch_size": 500, "envs": 1,
                   "net_arch": (64, 64), "eval_every": 20_000, "eval_missions": 20}
#: options of the sb3 backend only (dest -> option)
_SB3_ONLY = {"initial_planner": "--initial-planner", "n_steps": "--n-steps", "shaping": "--shaping", "sde": "--sde",
             "bid_mode": "--bid-mode", "planner_latency_range": "--planner-latency-range",
             "planner_latency_zero": "--planner-latency-zero", "value_arch": "--value-arch",
             "log_std_init": "--log-std-init", "pretrain_steps": "--pretrain-steps",
             "pretrain_epochs": "--pretrain-epochs", "teacher": "--teacher", "checkpoint_every": "--checkpoint-every",
             "threads": "--threads", "resume": "--resume"}
#: options of the rllib backend only
_RLLIB_ONLY = {"num_env_runners": "--num-env-runners", "ray_address": "--ray-address", "train_batch": "--train-batch"}


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    d = TrainConfig()
    r = _RLLIB_DEFAULTS
    p = subparsers.add_parser("train", help="train a PPO bidding policy (needs the rl extra; rllib: the rllib extra)",
                              description="Train one PPO policy shared by all robots on glocal_v0 missions, with "
                              "stable-baselines3 (--backend sb3, default) or RLlib on Ray (--backend rllib).")
    p.add_argument("--backend", choices=BACKENDS, default="sb3",
                   help="sb3 (default: SB3 PPO in this process, train.rl) or rllib (RLlib multi-agent PPO on Ray, "
                        "train.marl.rllib; needs the rllib extra)")
    p.add_argument("--num-env-runners", type=_runners, default=None, metavar="N",
                   help="rllib: Ray actors sampling rollouts, 0 to sample in this process (default 0)")
    p.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="rllib: join the Ray cluster at ADDR (HOST:PORT of `ray start --head`, ray://HOST:PORT, "
                        "auto; default $RAY_ADDRESS, else a local Ray)")
    p.add_argument("--train-batch", type=int, default=None, metavar="STEPS",
                   help="rllib: robot-steps per PPO iteration (default 4000)")
    p.add_argument("--out", type=Path, default=Path("runs/ppo"), help="output directory (default runs/ppo)")
    p.add_argument("--steps", type=int, default=None,
                   help=f"robot-steps to train (default {d.total_steps}; rllib {r['steps']})")
    p.add_argument("--tasks", nargs="+", type=int, default=None, metavar="N",
                   help=f"task counts drawn per episode (default {' '.join(map(str, d.tasks))}; "
                        f"rllib {' '.join(map(str, r['tasks']))})")
    p.add_argument("--failures", nargs="+", type=int, default=d.failures, metavar="F",
                   help=f"failure counts drawn per episode (default {' '.join(map(str, d.failures))})")
    p.add_argument("--agents", type=int, default=d.agents, help=f"robots (default {d.agents})")
    p.add_argument("--replan", choices=("blocking", "background"), default=None,
                   help="re-planning of the training missions: blocking (the paper's, default) or background "
                        "(repair at once, plan meanwhile, adopt if shorter)")
    p.add_argument("--disturbance", nargs="+", default=None, metavar="SPEC",
                   help="further disturbances in every training mission, KIND[:COUNT][:KEY=VALUE,...] "
                        "(partial:1 temporary:1 new_tasks:2; glocal_env.disturbances)")
    p.add_argument("--planners", nargs="+", default=None, metavar="SPEC",
                   help=f"planner specs drawn per episode, NAME or ga:POPxGEN (default {' '.join(d.planners)}; "
                        f"rllib {' '.join(r['planners'])})")
    p.add_argument("--initial-planner", default=None, metavar="SPEC",
                   help="planner spec of every mission's initial plan, NAME or ga:POPxGEN (default: the episode's planner)")
    p.add_argument("--envs", type=int, default=None,
                   help=f"env copies (default {d.n_envs}; rllib: per env runner, {r['envs']})")
    p.add_argument("--n-steps", type=int, default=d.n_steps, help=f"PPO rollout steps per slot (default {d.n_steps})")
    p.add_argument("--batch-size", type=int, default=None,
                   help=f"PPO minibatch (default {d.batch_size}; rllib {r['batch_size']})")
    p.add_argument("--epochs", type=int, default=d.n_epochs, help=f"PPO epochs per rollout (default {d.n_epochs})")
    p.add_argument("--lr", type=float, default=d.learning_rate, help=f"learning rate (default {d.learning_rate})")
    p.add_argument("--net-arch", type=lambda t: _ints(t) if t.strip() else (), default=None,
                   help="actor hidden layers, e.g. 64,64; '' (default) for a linear bid function; rllib: actor and "
                        f"critic layers (default {','.join(map(str, r['net_arch']))})")
    p.add_argument("--shaping", type=float, default=d.shaping,
                   help=f"weight of the potential-based load shaping, 0 for none (default {d.shaping})")
    p.add_argument("--sde", action="store_true", help="state-dependent exploration (SB3 use_sde)")
    p.add_argument("--gamma", type=float, default=d.gamma, help=f"discount (default {d.gamma})")
    p.add_argument("--gae-lambda", type=float, default=d.gae_lambda, help=f"GAE lambda (default {d.gae_lambda})")
    p.add_argument("--ent-coef", type=float, default=d.ent_coef, help=f"entropy bonus (default {d.ent_coef})")
    p.add_argument("--bid-mode", choices=("positive", "decline", "decide"), default=d.bid_mode,
                   help="positive: only rank robots (never call the planner); decline: may call it; decide: a "
                        "team-level decider choosing per round min-max repair or the planner (learned-adaptive)")
    p.add_argument("--planner-latency-range", nargs=2, type=float, default=None, metavar=("LOW", "HIGH"),
                   help="draw each episode's re-plan latency [ticks] log-uniformly in [LOW, HIGH] (fixed model)")
    p.add_argument("--planner-latency-zero", type=float, default=d.planner_latency_zero, metavar="P",
                   help="with --planner-latency-range: probability of a zero latency instead (default 0)")
    p.add_argument("--value-arch", type=lambda t: _ints(t) if t.strip() else (), default=d.value_arch,
                   help=f"critic hidden layers (default {','.join(map(str, d.value_arch))})")
    p.add_argument("--log-std-init", type=float, default=d.log_std_init,
                   help=f"initial log std of the bid noise (default {d.log_std_init})")
    p.add_argument("--pretrain-steps", type=int, default=d.pretrain_steps,
                   help=f"robot-steps of teacher play cloned before PPO, 0 for none (default {d.pretrain_steps})")
    p.add_argument("--pretrain-epochs", type=int, default=d.pretrain_epochs,
                   help=f"Adam passes over the cloned teacher play (default {d.pretrain_epochs})")
    p.add_argument("--teacher", default=d.teacher, help=f"policy cloned before PPO (default {d.teacher})")
    p.add_argument("--eval-every", type=int, default=None,
                   help=f"robot-steps between validation runs (default {d.eval_every}; rllib {r['eval_every']})")
    p.add_argument("--eval-missions", type=int, default=None,
                   help=f"validation missions (default {d.eval_missions}; rllib {r['eval_missions']}, 0 for none)")
    p.add_argument("--seed", type=int, default=d.seed, help=f"base seed of the training missions (default {d.seed})")
    p.add_argument("--checkpoint-every", type=int, default=d.checkpoint_every,
                   help=f"robot-steps between checkpoints (default {d.checkpoint_every})")
    p.add_argument("--threads", type=int, default=d.threads, help=f"torch threads (default {d.threads})")
    p.add_argument("--resume", type=Path, default=None, help="continue from this checkpoint (.zip)")
    p.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    p.set_defaults(func=run_train)

    e = subparsers.add_parser("evaluate", help="compare a checkpoint with glocal and minmax-auction",
                              description="Shortcut for `glocal experiment --approaches glocal minmax-auction PATH` "
                              "on one cell; writes its outputs and evaluate.csv into --out.")
    e.add_argument("--policy", required=True,
                   help="checkpoint (an SB3 .zip, a torch actor .pt, an RLlib checkpoint folder) or registered "
                        "policy name")
    e.add_argument("--tasks", nargs="+", type=int, default=(100,), metavar="N", help="task counts (default 100)")
    e.add_argument("--failures", nargs="+", type=int, default=(3,), metavar="F", help="failure counts (default 3)")
    e.add_argument("--agents", type=int, default=10, help="robots (default 10)")
    e.add_argument("--reps", type=int, default=30, help="paired repetitions per cell (default 30)")
    e.add_argument("--seed", type=int, default=0, help="experiment base seed (default 0)")
    e.add_argument("--planner", default="ga", help="planner of the missions (default ga, the paper's)")
    e.add_argument("--generations", type=int, default=None, help="GA generations (default the planner's)")
    e.add_argument("--population", type=int, default=None, help="GA population (default the planner's)")
    e.add_argument("--baselines", nargs="+", default=("glocal", "minmax-auction"), metavar="NAME",
                   help="approaches to compare with (default glocal minmax-auction)")
    e.add_argument("--executor", default="serial", help="serial|process|ray (default serial)")
    e.add_argument("--workers", type=int, default=None, help="processes for --executor process")
    e.add_argument("--out", type=Path, default=Path("runs/evaluate"), help="output directory")
    e.set_defaults(func=run_evaluate)


#: TrainConfig fields whose command-line option has another name (errors name the option)
_OPTION_OF = {"total_steps": "--steps", "n_envs": "--envs", "n_epochs": "--epochs", "learning_rate": "--lr"}


def _train_config(**fields) -> TrainConfig:
    """``TrainConfig(**fields)``; an error names the option the user typed, not the field."""
    try:
        return TrainConfig(**fields)
    except (ValueError, TypeError) as exc:
        field, sep, rest = str(exc).partition(":")
        if not sep or field not in fields:
            raise
        raise type(exc)(f"{_OPTION_OF.get(field, '--' + field.replace('_', '-'))}:{rest}") from None


def _env_kwargs(args: argparse.Namespace) -> tuple[tuple[str, object], ...]:
    return (((("disturbances", tuple(args.disturbance)),) if args.disturbance else ())
            + ((("replan", args.replan),) if args.replan else ()))


def run_train(args: argparse.Namespace) -> int:
    if args.backend not in BACKENDS:  # argparse's choices refuse it on the command line; this is for callers
        raise ValueError(f"--backend: expected one of {', '.join(BACKENDS)}, got {args.backend!r}")
    foreign = _RLLIB_ONLY if args.backend == "sb3" else _SB3_ONLY
    other = "rllib" if args.backend == "sb3" else "sb3"
    for dest, option in foreign.items():
        if getattr(args, dest) not in (None, TRAIN_DEFAULTS.get(dest)):
            raise ValueError(f"{option}: only for --backend {other} (this run is --backend {args.backend})")
    if args.backend == "rllib":
        return run_train_rllib(args)
    return run_train_sb3(args)


TRAIN_DEFAULTS = {"initial_planner": None, "n_steps": TrainConfig.n_steps, "shaping": TrainConfig.shaping,
                  "sde": False, "bid_mode": TrainConfig.bid_mode, "planner_latency_range": None,
                  "planner_latency_zero": TrainConfig.planner_latency_zero, "value_arch": TrainConfig.value_arch,
                  "log_std_init": TrainConfig.log_std_init, "pretrain_steps": TrainConfig.pretrain_steps,
                  "pretrain_epochs": TrainConfig.pretrain_epochs, "teacher": TrainConfig.teacher,
                  "checkpoint_every": TrainConfig.checkpoint_every, "threads": TrainConfig.threads, "resume": None}
"""The sb3 backend's defaults of its own options (given with --backend rllib: an error)."""


def run_train_sb3(args: argparse.Namespace) -> int:
    from train.rl import train

    d = TrainConfig()

    def pick(value, default):
        return default if value is None else value

    config = _train_config(tasks=tuple(pick(args.tasks, d.tasks)), failures=tuple(args.failures), agents=args.agents,
                         planners=tuple(pick(args.planners, d.planners)), initial_planner=args.initial_planner,
                         total_steps=pick(args.steps, d.total_steps), n_envs=pick(args.envs, d.n_envs),
                         n_steps=args.n_steps, batch_size=pick(args.batch_size, d.batch_size), n_epochs=args.epochs,
                         learning_rate=args.lr, gamma=args.gamma, gae_lambda=args.gae_lambda,
                         net_arch=tuple(pick(args.net_arch, d.net_arch)), shaping=args.shaping, sde=args.sde,
                         ent_coef=args.ent_coef, seed=args.seed, checkpoint_every=args.checkpoint_every,
                         threads=args.threads, bid_mode=args.bid_mode, log_std_init=args.log_std_init,
                         pretrain_steps=args.pretrain_steps, pretrain_epochs=args.pretrain_epochs,
                         teacher=args.teacher, eval_every=pick(args.eval_every, d.eval_every),
                         eval_missions=pick(args.eval_missions, d.eval_missions), value_arch=tuple(args.value_arch),
                         planner_latency_range=None if args.planner_latency_range is None
                         else tuple(args.planner_latency_range),
                         planner_latency_zero=args.planner_latency_zero,
                         env_kwargs=_env_kwargs(args))
    if args.resume is not None and not args.resume.is_file():
        raise FileNotFoundError(f"--resume: {args.resume} does not exist")
    train(config, args.out, resume=args.resume, progress=not args.no_progress)
    print(f"wrote {args.out / 'final.zip'} (training log {args.out / 'progress.csv'}, "
          f"curve {args.out / 'training_curve.png'})")
    return 0


#: RllibConfig fields whose command-line option has another name (errors name the option)
_RLLIB_OPTION_OF = {"total_steps": "--steps", "minibatch": "--batch-size", "envs_per_runner": "--envs",
                    "ray_address": "--ray-address"}


def run_train_rllib(args: argparse.Namespace) -> int:
    from train.marl import rllib

    r = _RLLIB_DEFAULTS

    def pick(value, name):
        return r[name] if value is None else value

    fields = dict(tasks=tuple(pick(args.tasks, "tasks")), failures=tuple(args.failures), agents=args.agents,
                  planners=tuple(pick(args.planners, "planners")), seed=args.seed, env_kwargs=_env_kwargs(args),
                  total_steps=pick(args.steps, "steps"), minibatch=pick(args.batch_size, "batch_size"),
                  epochs=args.epochs, lr=args.lr, gamma=args.gamma, gae_lambda=args.gae_lambda,
                  ent_coef=args.ent_coef, net_arch=tuple(pick(args.net_arch, "net_arch")),
                  num_env_runners=0 if args.num_env_runners is None else args.num_env_runners,
                  envs_per_runner=pick(args.envs, "envs"), eval_every=pick(args.eval_every, "eval_every"),
                  eval_missions=pick(args.eval_missions, "eval_missions"))
    if args.train_batch is not None:
        fields["train_batch"] = args.train_batch
    try:
        config = rllib.RllibConfig(**fields)
        checkpoint = rllib.train(config, args.out, ray_address=args.ray_address, progress=not args.no_progress)
    except (ValueError, TypeError) as exc:
        field, sep, rest = str(exc).partition(":")
        if not sep or field not in {*fields, "ray_address", "train_batch"}:
            raise
        option = _RLLIB_OPTION_OF.get(field, "--" + field.replace("_", "-"))
        raise type(exc)(f"{option}:{rest}") from None
    print(f"wrote {checkpoint} (evaluate it: glocal evaluate --policy {checkpoint}; training log "
          f"{args.out / 'progress.csv'}, validation {args.out / 'eval.csv'})")
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    from train import stats
    from train.experiment import ExperimentConfig, run_experiment, write_outputs
    from train.tables import write_csv

    baselines = tuple(args.baselines)
    approaches = baselines + (str(args.policy),)
    config = ExperimentConfig(approaches=approaches, n_tasks=tuple(args.tasks), n_agents=(args.agents,),
                              failures=tuple(args.failures), reps=args.reps, seed=args.seed,
                              planners=(args.planner,),
                              budgets={args.planner: (args.population, args.generations)})
    rows = run_experiment(config, args.out, executor=args.executor, workers=args.workers,
                          policies=getattr(args, "policies", None))
    report = write_outputs(args.out, rows, approaches, reference=baselines[0] if baselines else "planner-only")
    mine = [r for r in rows if r["approach"] in (str(args.policy), *baselines)]
    table = [c for b in baselines for c in stats.compare(mine, b) if c["approach"] == str(args.policy)]
    write_csv(args.out / "evaluate.csv", table)
    print(format_comparison(table, rows))
    print(f"\n{len(rows)} missions in {args.out}; wrote evaluate.csv, " + ", ".join(f.name for f in report.files))
    return 0


def format_comparison(table: list[dict], rows: list[dict]) -> str:
    """One line per (cell, baseline): medians, ratio, paired signed-rank p, planner-call share."""
    lines = [f"{'n':>4} {'f':>2} {'baseline':<16} {'median':>10} {'base med':>10} {'ratio':>7} "
             f"{'p(signed)':>9} {'pairs':>5}  planner calls/failure"]
    for c in table:
        same = [r for r in rows if r["approach"] == c["approach"] and r["n_tasks"] == c["n_tasks"]
                and r["failures"] == c["failures"]]
        calls = sum(r["planner_calls"] for r in same)
        injected = sum(r["failures_injected"] for r in same)
        share = f"{calls}/{injected}" if injected else "-"
        lines.append(f"{c['n_tasks']:>4} {c['failures']:>2} {c['reference']:<16} {c['median']:>10.1f} "
                     f"{c['reference_median']:>10.1f} {c['median'] / c['reference_median']:>7.4f} "
                     f"{c['signed_rank_p']:>9.2g} {c['pairs']:>5}  {share}")
    return "\n".join(lines)
