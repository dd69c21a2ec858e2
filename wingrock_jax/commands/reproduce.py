"""``wingrock reproduce``: every figure of the paper, ``summary.json`` and a table, in one run."""

import argparse
import os
from pathlib import Path

DEFAULT_OUT = "wingrock-output"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="compute and draw Figs. 1-10 of the paper, write summary.json",
        description="Compute every figure of Ananthkrishnan & Sudhakar (1996) and a summary of the key numbers "
        "(Hopf point, criticality, folds per ω, the basic model's cycle at 14.3 deg).",
    )
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default ./{DEFAULT_OUT})")
    parser.add_argument("--format", default="png", choices=("png", "pdf", "svg"), help="figure format (default png)")
    parser.add_argument(
        "--cache-dir",
        help="persistent JAX compilation cache directory (default $WINGROCK_JAX_CACHE or ~/.cache/wingrock-jax/xla)",
    )
    parser.set_defaults(handler=run)


def use_cache_dir(path: str) -> None:
    """Point JAX's persistent compilation cache at ``path`` (created if missing).

    Takes effect for programs compiled afterwards in this process (the cache is re-initialised
    on its next use). ``ValueError`` if the directory cannot be created.
    """
    import jax
    from jax.experimental.compilation_cache import compilation_cache

    try:
        os.makedirs(path, exist_ok=True)
    except OSError as err:
        raise ValueError(f"cache-dir must be a writable directory, got {path!r} ({err.strerror})") from None
    os.environ["WINGROCK_JAX_CACHE"] = path
    jax.config.update("jax_compilation_cache_dir", str(Path(path).resolve()))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    compilation_cache.reset_cache()


def run(args: argparse.Namespace) -> int:
    if args.cache_dir is not None:
        use_cache_dir(args.cache_dir)
    from ..reproduce import reproduce

    reproduce(Path(args.out), args.format)
    return 0
