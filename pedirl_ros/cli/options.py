"""Command-line options shared by subcommands: the world and the model's parameters."""

from __future__ import annotations

import argparse

from pedirl_ros.core.limits import LIMITS, MIB
from pedirl_ros.core.params import DEFAULT_PARAMS, OBSERVING, ModelParams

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
    parser: argparse.ArgumentParser, *, l_max: int = DEFAULT_PARAMS.l_max, world: bool = True, seed: bool = True
) -> None:
    """--world and the model flags (--lambda is the paper's lambda, a temperature: larger = more random).

    world/seed: also add --world and --seed (leave them out where the input names the world, or nothing
    is sampled)."""
    if world:
        parser.add_argument("--world", default="exp2", help="shipped world name or path to a world YAML (default exp2)")
    d = DEFAULT_PARAMS
    parser.add_argument("--lambda", dest="temperature", type=float, default=d.temperature,
                        help=f"Boltzmann temperature lambda of the doing policy, > 0 (default {d.temperature:g})")
    parser.add_argument("--alpha", type=float, default=d.alpha,
                        help=f"teacher maximisation alpha, >= 0 (default {d.alpha:g})")
    parser.add_argument("--lmax", dest="l_max", type=int, default=l_max,
                        help=f"maximum trajectory length l_max, >= 1 (default {l_max})")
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


def model_params(args: argparse.Namespace) -> ModelParams:
    """ModelParams from parsed flags; ModelError (exit 2) on values out of range."""
    return ModelParams(
        temperature=args.temperature,
        alpha=args.alpha,
        l_max=args.l_max,
        p_min=args.p_min,
        discount=args.discount,
        include_cutoff=args.cutoff,
        max_model_mb=args.max_model_mb,
        observing=getattr(args, "observing", DEFAULT_PARAMS.observing),
    )
