"""``wingrock reproduce``: every figure of the paper, ``summary.json`` and a table, in one run."""

import argparse
from pathlib import Path

from .common import command_help

DEFAULT_OUT = "wingrock-output"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="compute and draw Figs. 1-10 of the paper and a design chart, write summary.json",
        **command_help(
            "Compute every figure of Ananthkrishnan & Sudhakar (1996) and a summary of the key numbers "
            "(Hopf point, criticality, folds per ω, the basic model's cycle at 14.3 deg).",
            "wingrock reproduce --out figs --format pdf",
        ),
    )
    parser.add_argument(
        "--out",
        default=DEFAULT_OUT,
        help=f"output folder (default ./{DEFAULT_OUT}): new, empty, or from an earlier run (its set is replaced "
        "as a whole when the new one is complete)",
    )
    parser.add_argument("--format", default="png", choices=("png", "pdf", "svg"), help="figure format (default png)")
    parser.add_argument(
        "--cache-dir",
        help="persistent JAX compilation cache directory (default $WINGROCK_JAX_CACHE or ~/.cache/wingrock-jax/xla)",
    )
    parser.add_argument(
        "--chunk-size",
        type=int,
        default=1,
        help="members per compiled call of the 64-branch design-chart sweep (default 1: one after another "
        "through the single-branch program, nothing more to compile; 64: one batch, its own program)",
    )
    parser.set_defaults(handler=run, compile_bound=True)  # see _jax_setup.favour_compile_time


def run(args: argparse.Namespace) -> int:
    from .._jax_setup import use_cache_dir
    from ..wingrock._reproduce import check_chunk_size, reproduce

    check_chunk_size(args.chunk_size)  # before anything is created (the cache folder, the output folder)
    if args.cache_dir is not None:
        use_cache_dir(args.cache_dir)
    reproduce(Path(args.out), args.format, chunk_size=args.chunk_size)
    return 0
