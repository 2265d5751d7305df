"""Command-line options shared by subcommands: the world and the model's parameters."""

from __future__ import annotations

import argparse
import sys

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.limits import LIMITS, MIB
from pedirl_ros.core.params import DEFAULT_PARAMS, OBSERVING, BeliefParams, ModelParams

SEED_MAX = 2**63 - 1


def seed_arg(text: str) -> int:
    """argparse type of every --seed: an integer in [0, 2^63 - 1] (what numpy's generators accept), so a bad
    seed is argparse's one line and exit 2, not a traceback from deep in the sampler."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, {SEED_MAX}], got {text!r}") from None
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, {SEED_MAX}], got {value}")
    return value


def add_model_arguments(
    parser: argparse.ArgumentParser, *, l_max: int = DEFAULT_PARAMS.l_max, world: bool = True, seed: bool = True,
    belief: bool = False,
) -> None:
    """--world and the model flags (--lambda is the paper's lambda, a temperature: larger = more random).

    world/seed: also add --world and --seed (leave them out where the input names the world, or nothing
    is sampled). belief: the command can run the belief planner, whose l_max --lmax is too when given (read
    them with `planner_params`); --horizon is its deprecated name."""
    if world:
        parser.add_argument("--world", default="exp2", help="shipped world name or path to a world YAML (default exp2)")
    d = DEFAULT_PARAMS
    parser.add_argument("--lambda", dest="temperature", type=float, default=d.temperature,
                        help=f"Boltzmann temperature lambda of the doing policy, > 0 (default {d.temperature:g})")
    parser.add_argument("--alpha", type=float, default=d.alpha,
                        help=f"teacher maximisation alpha, >= 0 (default {d.alpha:g})")
    if belief:
        parser.add_argument("--lmax", dest="l_max", type=int, default=None,
                            help=f"maximum trajectory length l_max, >= 1 (default {l_max}; the belief planner: "
                                 "chosen per demonstration from the gain)")
        parser.add_argument("--horizon", type=int, default=None, help="deprecated name of --lmax")
    else:
        parser.add_argument("--lmax", dest="l_max", type=int, default=l_max,
                            help=f"maximum trajectory length l_max, >= 1 (default {l_max})")
    parser.set_defaults(default_l_max=l_max)
    parser.add_argument("--pmin", dest="p_min", type=float, default=d.p_min,
                        help=f"minimum doing probability p_min, in [0, 1) (default {d.p_min:g})")
    parser.add_argument("--discount", type=float, default=None, help="discount in [0, 1] (default: the world's)")
    parser.add_argument("--cutoff", action="store_true",
                        help="also keep trajectories cut off at l_max (default: complete trajectories only)")
    parser.add_argument("--max-model-mb", dest="max_model_mb", type=float, default=None,
                        help=f"memory budget of the trajectory set, MiB (default {LIMITS.trajectory_bytes // MIB})")
    if seed:
        parser.add_argument("--observing", choices=OBSERVING, default=d.observing,
                        help="P_doing in Eq. 3: raw (the product of Eq. 2's action probabilities, default) or set "
                             "(renormalised over the kept set; docs/model.md)")
    parser.add_argument("--seed", type=seed_arg, default=0, help="random seed for sampling (default 0)")


def model_params(args: argparse.Namespace, *, l_max: int | None = None) -> ModelParams:
    """ModelParams from parsed flags (l_max: instead of --lmax); ModelError (exit 2) on values out of range."""
    if l_max is None:
        l_max = args.default_l_max if args.l_max is None else args.l_max
    return ModelParams(
        temperature=args.temperature,
        alpha=args.alpha,
        l_max=l_max,
        p_min=args.p_min,
        discount=args.discount,
        include_cutoff=args.cutoff,
        max_model_mb=args.max_model_mb,
        observing=getattr(args, "observing", DEFAULT_PARAMS.observing),
    )


def planner_params(args: argparse.Namespace, **belief: object) -> tuple[ModelParams, BeliefParams]:
    """The model's and the belief planner's parameters (belief: BeliefParams fields besides l_max).

    --lmax (or its deprecated name --horizon, with a one-line warning) given: every planner's demonstrations
    have at most l_max actions (the exact planner's l_max at most LIMITS.l_max, since it enumerates; with
    --planner belief the exact planner's default is kept, unused). Not given: the exact planner uses the
    command's default, the belief planner chooses each demonstration's length from the gain."""
    given = args.l_max
    if args.horizon is not None:
        prog = " ".join(filter(None, ("pedirl", getattr(args, "command", None))))
        print(f"{prog}: warning: --horizon is deprecated: use --lmax", file=sys.stderr)
        given = args.horizon if given is None else given
    if given is not None and given < 1:
        raise ModelError(f"l_max (--lmax): expected an integer >= 1, got {given}")
    exact = args.default_l_max if given is None or getattr(args, "planner", None) == "belief" else given
    return model_params(args, l_max=exact), BeliefParams(l_max=given, **belief)  # type: ignore[arg-type]
