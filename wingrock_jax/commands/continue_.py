"""``wingrock continue FILE.py:FUNC``: equilibria, Hopf points and cycles of a user's own field.

``FUNC(x, p)`` returns dx/dt for a state array x and a dict p of scalars. The equilibrium near
``--x0`` is corrected at the start of ``--range`` and continued over it; its Hopf points are
located, and the cycles born at each are continued until the range ends, the period passes
``--max-period``, or the branch stops with its reason (:mod:`wingrock_jax._field_sweep`).
``--sweep`` runs every member of a grid of parameter sets as one vmapped batch.
"""

import contextlib
import functools
import hashlib
import itertools
import math
import sys
import traceback
from pathlib import Path

import numpy as np

from ..outputs import check_distinct, check_output
from ..records import (
    ending,
    finite,
    hopf_point_record,
    max_abs_multipliers,
    point_record,
    special_point_record,
)
from ..results import Status
from ..validation import as_number, parse_list_or_range
from .common import (
    add_json_arg,
    add_progress_arg,
    add_step_args,
    command_help,
    max_points_note,
    saved_steps,
    step_settings,
    write_json,
)

MAX_MEMBERS = 1024  # parameter sets per --sweep grid (each one whole equilibrium and cycle branch)
MAX_PROBE_STATES = 64  # largest state dimension tried when --x0 is not given
MAX_RANGE = 1e15  # largest |LO|, |HI| of --range
MAX_SWITCH_DEPTH = 8  # levels of --switch (a period-doubling cascade doubles the period at each)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "continue",
        help="equilibria, Hopf points and cycles of your own vector field FILE.py:FUNC",
        **command_help(
            "Continue the equilibrium of your own vector field FUNC(x, p) (x the state array, p a dict of "
            "scalars; defined in FILE.py) over a parameter range, locate its Hopf points, and continue the "
            "cycles born at each, with their Floquet stability and their folds, period doublings and torus "
            "points. --sweep repeats it for every parameter set of a grid, as one batch. Prints a table; "
            "--json writes every result, --csv every cycle's point, --plot the bifurcation diagram.",
            "wingrock continue examples/bautin.py:bautin --parameter mu --range=-1:0.5 --sweep a=0.5,1 --json b.json\n"
            "  wingrock continue --from b.json:1 --range=-1:1   (on from the special point labelled 1)",
        ),
    )
    parser.add_argument(
        "field", nargs="?", metavar="FILE.py:FUNC", help="the Python file and the name of the vector field in it"
    )
    parser.add_argument("--parameter", metavar="NAME", help="the key of p to continue in (required)")
    parser.add_argument(
        "--range",
        metavar="LO:HI",
        help="the parameter range, LO < HI (--range -1:0.5 and --range=-1:0.5 alike; required, but "
        "with --from, whose default is the saved run's)",
    )
    parser.add_argument(
        "--from",
        dest="from_",
        metavar="FILE.json:LABEL",
        help="restart from the special point LABEL of a saved --json (its 'label'), as AUTO-07p's IRS: "
        "a cycle branch goes on from there the way it went; from a fold of the equilibria the run is "
        "made again, its equilibria from the fold; with the saved run's field and parameters, and "
        "--range, --max-period and the step flags may be given anew",
    )
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a fixed parameter value (repeatable); every key FUNC reads must be given",
    )
    parser.add_argument(
        "--x0",
        metavar="V1,V2,...",
        help="guess of the equilibrium at LO (default zeros; its length "
        "is the state dimension, else found by calling FUNC on zero states)",
    )
    parser.add_argument(
        "--max-period",
        metavar="T",
        help="stop a cycle branch when its period passes T (time units of "
        'FUNC), with the termination "period bound reached" (homoclinic approaches)',
    )
    parser.add_argument(
        "--phase",
        choices=("integral", "component"),  # shooting.PHASES; default "integral" (parse_inputs)
        help="phase condition of the cycles: 'integral' (default), AUTO-07p's integral condition against "
        "the last orbit; 'component', x_0(0) = x_H,0 (a fixed plane through the Hopf equilibrium)",
    )
    parser.add_argument(
        "--sweep",
        action="append",
        default=[],
        metavar="NAME=LIST|START:STOP:N",
        help=f"sweep a parameter over a list a,b,c or START:STOP:N values (repeatable: the grid "
        f"product, at most {MAX_MEMBERS} sets), run as one batch",
    )
    parser.add_argument(
        "--switch",
        metavar="DEPTH",
        help=f"continue the cycles again with the switch to multiple "
        f"shooting where they grow too unstable, detect their branch points, and follow the branches "
        f"leaving every branch point and period doubling, DEPTH levels deep (0 to {MAX_SWITCH_DEPTH}); "
        f"in the JSON each branch records its parent and the point it came from",
    )
    add_step_args(
        parser,
        "each cycle branch",
        "defaults: 300 points, ds = min(0.01, width/100), ds_min = 1e-7, ds_max = min(0.05, width/20) of "
        "the range's width (the equilibria take steps of their own, 1/200 to 1/20 of it)",
    )
    add_json_arg(parser)
    parser.add_argument(
        "--csv",
        metavar="FILE",
        help="write the points of every cycle branch as CSV, one row per point, under the JSON's names and in "
        "the field's units (member, its parameters p_NAME, branch, from_hopf, param, period, stable, "
        "max_abs_multiplier, amplitude)",
    )
    parser.add_argument(
        "--plot",
        metavar="FILE",
        help="draw the bifurcation diagram (max |x − x_H| against the "
        "parameter; stable solid, unstable dashed, special points marked)",
    )
    add_progress_arg(parser)
    parser.set_defaults(handler=run, compile_bound=True)  # one program per process: see _jax_setup


def parse_range(text: str) -> tuple[float, float]:
    """(LO, HI) from ``LO:HI``; one-line ValueError unless both are finite and LO < HI."""
    parts = str(text).split(":")
    if len(parts) != 2:
        raise ValueError(f"--range must be LO:HI, got {text!r}")
    lo, hi = (as_number("--range LO/HI", p) for p in parts)
    if not lo < hi:
        raise ValueError(f"--range must have LO < HI (a non-empty range), got {text!r}")
    if max(abs(lo), abs(hi)) > MAX_RANGE:
        raise ValueError(
            f"--range LO and HI must lie in [{-MAX_RANGE:g}, {MAX_RANGE:g}] (beyond, float64 resolves the "
            f"parameter to worse than 0.1: rescale it), got {text!r}"
        )
    return lo, hi


def step_options(args, lo: float, hi: float, saved: dict | None = None) -> dict:
    """The cycles' continuation settings (:func:`~wingrock_jax._field_sweep.cycle_settings` over
    the range, then ``saved`` (a restart's saved steps, :data:`~wingrock_jax.commands.common.STEP_KEYS`), then the step flags:
    :func:`~wingrock_jax.commands.common.step_settings`); a range narrower than the step limits
    allow is refused naming ``--range``."""
    from .._continuation import ContinuationOptions
    from .._field_sweep import cycle_settings

    width = hi - lo
    defaults = {**cycle_settings(lo, hi), **(saved or {})}
    settings = step_settings(args, defaults)
    ds_min = defaults["ds_min"] if args.ds_min is None else settings["ds_min"]
    if width / 20 < ds_min:
        flag = "the default --ds-min" if args.ds_min is None else "--ds-min"
        raise ValueError(
            f"--range {args.range} is too narrow for the step limits: its width {width:g} must be at least "
            f"20 × the smallest step ({flag} {ds_min:g}), {20 * ds_min:g}; widen --range or lower --ds-min"
        )
    ContinuationOptions(**settings)  # the same checks the pipeline makes, already passed by the flags
    return settings


def parse_assignment(option: str, text: str) -> tuple[str, str]:
    name, sep, value = str(text).partition("=")
    if not sep or not name.strip() or not value.strip():
        raise ValueError(f"{option} must be NAME=VALUE, got {text!r}")
    return name.strip(), value.strip()


def parse_inputs(args) -> dict:
    """Every option checked before anything is loaded or computed (one-line ValueErrors); with
    ``--from``, the saved run's (:func:`~wingrock_jax.commands.continue_restart.restart_inputs`)."""
    if args.from_ is not None:
        from .continue_restart import restart_inputs

        return restart_inputs(args)
    missing = [
        flag
        for flag, v in (("FILE.py:FUNC", args.field), ("--parameter", args.parameter), ("--range", args.range))
        if v is None
    ]
    if missing:
        raise ValueError(
            f"{', '.join(missing)} required (or --from FILE.json:LABEL, to restart from a saved run's point)"
        )
    path, sep, func = str(args.field).rpartition(":")
    if not sep or not path or not func:
        raise ValueError(f"FILE.py:FUNC must name a file and a function, got {args.field!r}")
    if not Path(path).is_file():
        raise ValueError(f"FILE.py:FUNC: no such file {path!r}")
    lo, hi = parse_range(args.range)
    params = {}
    for text in args.param:
        name, value = parse_assignment("--param", text)
        if name in params:
            raise ValueError(f"--param {name} is given twice: give each parameter once")
        params[name] = as_number(f"--param {name}", value)
    axes = {}
    for text in args.sweep:
        name, values = parse_assignment("--sweep", text)
        if name in axes:
            raise ValueError(f"--sweep {name} is given twice: give one list or range per parameter")
        axes[name] = parse_list_or_range(f"--sweep {name}", values, MAX_MEMBERS)
    for name in (*params, *axes):
        if name == args.parameter:
            raise ValueError(
                f"{name!r} is the continued --parameter: it takes the values of --range, not --param/--sweep"
            )
    both = set(params) & set(axes)
    if both:
        raise ValueError(f"{sorted(both)[0]!r} is given by both --param and --sweep")
    size = math.prod(len(v) for v in axes.values())
    if size > MAX_MEMBERS:
        raise ValueError(f"the --sweep grid has {size} parameter sets; at most {MAX_MEMBERS}")
    x0 = None if args.x0 is None else [as_number("--x0", v) for v in str(args.x0).split(",")]
    max_period = math.inf
    if args.max_period is not None:
        max_period = as_number("--max-period", args.max_period)
        if not max_period > 0:
            raise ValueError(f"--max-period must be > 0, got {args.max_period!r}")
    switch = getattr(args, "switch", None)
    if switch is not None:
        text = str(switch).strip()
        if not text.isdigit() or not 0 <= int(text) <= MAX_SWITCH_DEPTH:
            raise ValueError(f"--switch must be an integer DEPTH from 0 to {MAX_SWITCH_DEPTH}, got {args.switch!r}")
        switch = int(text)
    steps = step_options(args, lo, hi)
    check_outputs(args)
    return {
        "path": path,
        "func": func,
        "parameter": args.parameter,
        "range": (lo, hi),
        "params": params,
        "axes": axes,
        "x0": x0,
        "phase": args.phase or "integral",
        "max_period": max_period,
        "switch": switch,
        "steps": steps,
    }


def check_outputs(args) -> None:
    """``--json``, ``--csv`` and ``--plot`` checked before anything is computed (one-line ValueErrors)."""
    kinds = {"json": "json", "csv": "csv", "plot": "figure"}
    outputs = {f"--{k}": getattr(args, k) for k in kinds if getattr(args, k, None) is not None}
    for option, target in outputs.items():
        check_output(option, target, kinds[option[2:]], allow_stdout=option == "--json")
    check_distinct(**outputs)


def saved_inputs(inputs: dict, x0) -> dict:
    """The document's ``inputs``: what a restart (``--from``) needs to run the same field again,
    in the field's units: ``field`` (the file's absolute path and the function), ``parameter``,
    ``range``, ``params`` (the fixed ones), ``sweep``, ``x0`` (the equilibrium guess used),
    ``phase``, ``max_period`` (null: none) and ``steps`` (:data:`~wingrock_jax.commands.common.STEP_KEYS`)."""
    return {
        "field": f"{Path(inputs['path']).resolve()}:{inputs['func']}",
        "parameter": inputs["parameter"],
        "range": list(inputs["range"]),
        "params": dict(inputs["params"]),
        "sweep": {k: list(v) for k, v in inputs["axes"].items()},
        "x0": [float(v) for v in x0],
        "phase": inputs["phase"],
        "max_period": finite(inputs["max_period"]),
        "steps": _effective_steps(inputs["steps"]),
    }


def _effective_steps(settings: dict) -> dict:
    """The :data:`~wingrock_jax.commands.common.STEP_KEYS` values of the cycles' options that
    ``settings`` make (its defaults included)."""
    from .._continuation import ContinuationOptions

    return saved_steps(ContinuationOptions(**settings))


def label_points(doc: dict) -> None:
    """Number the document's special points 1, 2, ... (their ``label``, which ``--from
    FILE.json:LABEL`` names), as AUTO-07p labels its solutions: member by member, the located
    folds of its equilibria (an unlocated one has the label None), then the special points of
    each cycle branch in branch order."""
    label = 0
    for member in doc["members"]:
        for fold in member["equilibrium"].get("folds", []):
            fold["label"] = None if fold["param"] is None else label + 1
            label += fold["param"] is not None
        for record in member["periodic"]:
            for sp in record["special_points"]:
                label += 1
                sp["label"] = label


def restarted_from(restart: dict) -> dict:
    """The document's ``restarted_from`` record of a ``--from`` restart
    (:func:`~wingrock_jax.commands.continue_restart.restart_inputs`'s ``"restart"``)."""
    return {"file": restart["file"], "label": restart["label"], "branch": restart["branch"], **restart["point"]}


def load_field(path: str, func: str):
    """The function ``func`` of the Python file ``path`` (imported as a module; a file imported
    before and not changed since is not imported again, so that the same function, and with it
    the programs compiled for it, serve every call of :func:`run` in one process). What the file
    prints while it is imported goes to stderr."""
    try:
        key = (str(Path(path).resolve()), hashlib.sha256(Path(path).read_bytes()).hexdigest())
    except OSError:
        key = (path, None)  # not a readable file: the import says why
    with contextlib.redirect_stdout(sys.stderr):
        module = _module(path, *key)
    field = getattr(module, func, None)
    if not callable(field):
        raise ValueError(f"FILE.py:FUNC: {path!r} defines no function {func!r}")
    return field


def field_store_key(path: str, func: str) -> str | None:
    """The key of the field's stored program (:func:`~wingrock_jax.field_pipeline`'s
    ``store_key``): the SHA-256 of the file's content and the function's name; None when the
    file cannot be read."""
    try:
        return f"{hashlib.sha256(Path(path).read_bytes()).hexdigest()}:{func}"
    except OSError:
        return None


@functools.lru_cache(maxsize=16)
def _module(path: str, resolved: str, digest):
    """The file ``path`` imported as a module, once per (``resolved`` path, ``digest`` of its
    contents)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"wingrock_user_field_{Path(path).stem}", path)
    if spec is None or spec.loader is None:
        raise ValueError(f"FILE.py:FUNC: {path!r} is not a Python file")
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except KeyboardInterrupt:
        raise
    except BaseException as err:  # the user's file: any error, SystemExit included, is bad input
        raise ValueError(f"FILE.py:FUNC: importing {_where(err, path)} failed: {_described(err)}") from None
    return module


def _where(err: BaseException | None, path: str, field=None) -> str:
    """``"FILE.py:LINE"``: the last line of the user's file ``path`` in the traceback of ``err``
    (else the line where ``field`` is defined, else the file alone)."""
    target = Path(path).resolve()
    line = None
    for frame in traceback.extract_tb(err.__traceback__) if err is not None else ():
        try:
            if Path(frame.filename).resolve() == target:
                line = frame.lineno
        except OSError:
            continue
    if line is None and field is not None:
        line = getattr(getattr(field, "__code__", None), "co_firstlineno", None)
    return f"{Path(path).name}:{line}" if line is not None else Path(path).name


def _described(err: BaseException) -> str:
    """``"Type: first line of its message"`` (``SystemExit: 3``)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return f"{type(err).__name__}: {lines[0]}" if lines else type(err).__name__


class _Recording(dict):
    """A parameter dict that records the keys read from it and those it did not hold; iterating
    over it (``**p``, ``p.items()``) reads them all."""

    def __init__(self, values):
        super().__init__(values)
        self.read = set()
        self.missing = []

    def __getitem__(self, key):
        self.read.add(key)
        try:
            return super().__getitem__(key)
        except KeyError:
            self.missing.append(key)
            raise

    def __getattr__(self, name):  # p.mu: the field treats p as an object
        raise AttributeError(f"p is a dict of the parameters: read p[{name!r}], not p.{name}")

    def get(self, key, default=None):
        self.read.add(key)
        return super().get(key, default)

    def __iter__(self):  # also takes ``**p`` off dict's fast path, which skips __getitem__
        self.read.update(super().keys())
        return super().__iter__()

    def keys(self):
        self.read.update(super().keys())
        return super().keys()

    def items(self):
        self.read.update(super().keys())
        return super().items()

    def values(self):
        self.read.update(super().keys())
        return super().values()


class _FieldError(ValueError):
    """The user's field raised, or returned something that is not a state's derivative."""


class _MissingKey(_FieldError):
    """The field read a parameter that is not given."""


class _Raised(_FieldError):
    """The field raised an exception of its own (the message shows it, with its line)."""


def _call(field, name, path, x, params):
    """``field(x, params)`` and the keys it read. A missing key is blamed on ``--param`` only when
    it is a parameter name the user could give (a string that is an identifier, looked up in p);
    any other exception is the field's own, shown with its line in ``path``."""
    p = _Recording(params)
    try:
        out = field(x, p)
    except KeyboardInterrupt:
        raise
    except BaseException as err:
        key = err.args[0] if isinstance(err, KeyError) and err.args else None
        if key is not None and any(key is k or key == k for k in p.missing):
            if isinstance(key, str) and key.isidentifier():
                raise _MissingKey(f"{name} reads p[{key!r}], which is not given: add --param {key}=VALUE") from None
            raise _FieldError(
                f"{_where(err, path, field)}: {name} reads p[{key!r}], but p holds the parameters by name "
                f"(--param NAME=VALUE, --parameter NAME): its keys are the strings {', '.join(map(repr, sorted(params)))}"
            ) from None
        raise _Raised(f"{_where(err, path, field)}: {name} raised {_described(err)}") from None
    return out, p.read


def _check_output(out, name: str, shape: tuple | None, source: str) -> None:
    """A one-line error unless ``out`` is a real floating-point array of ``shape`` (None: not yet
    known, only the type is checked); ``source`` says where that shape comes from (the flag that
    sets it)."""
    import numpy as np

    expected = f"a real floating-point array of the state's shape {shape or '(n,)'} ({source})"
    if not hasattr(out, "shape") or not hasattr(out, "dtype"):
        raise _FieldError(
            f"{name} returned a {type(out).__name__}; it must return {expected}: build it with jnp.stack or jnp.array"
        )
    if not np.issubdtype(np.dtype(out.dtype), np.floating):
        raise _FieldError(f"{name} returned an array of dtype {np.dtype(out.dtype).name}; it must return {expected}")
    if shape is not None and tuple(out.shape) != shape:
        hint = ""
        if source == "the length of --x0" and len(out.shape) == 1:
            hint = f": give --x0 with {out.shape[0]} values"
        raise _FieldError(f"{name} returned shape {tuple(out.shape)}; it must return {expected}{hint}")


def probe_field(field, name: str, x0, params: dict, path: str = "FILE.py"):
    """The state guess (n,) and a check of the field on it: it must take (x, p), run, return
    finite real values of the state's shape, be traceable and differentiable by JAX, and read
    every given parameter (one-line ValueErrors naming the field's file and line, or the flag).
    What the field prints goes to stderr."""
    with contextlib.redirect_stdout(sys.stderr):
        return _probe(field, name, x0, params, path)


def _probe(field, name, x0, params, path):
    import inspect

    import jax
    import jax.numpy as jnp
    import numpy as np

    try:
        inspect.signature(field).bind(None, None)
    except TypeError:
        raise _FieldError(
            f"{_where(None, path, field)}: {name}{inspect.signature(field)} must take two arguments, "
            "(x, p): the state array and a dict of the parameters"
        ) from None
    except ValueError:  # a builtin without a signature: its call says what is wrong
        pass
    source = "the length of --x0"
    if x0 is None:  # the smallest zero state the field accepts and maps to its own shape
        source = "found by calling it on zero states; give --x0 to set it"
        own = None  # the field's own error at the largest size tried
        for n in range(1, MAX_PROBE_STATES + 1):
            try:
                out, _ = _call(field, name, path, jnp.zeros(n), params)
            except _Raised as err:
                own = err
                continue
            if not hasattr(out, "shape"):  # a list or a number: wrong whatever the state's size
                _check_output(out, name, None, source)
            if tuple(out.shape) == (n,):
                x0 = [0.0] * n
                break
        else:
            if own is not None:
                raise ValueError(f"{own} (on zero states of size 1 to {MAX_PROBE_STATES}; give --x0)")
            raise ValueError(
                f"{name} does not return a state-shaped array for any zero state of size 1 to "
                f"{MAX_PROBE_STATES}: give --x0"
            )
    x = jnp.asarray(x0, dtype=jnp.float64)
    out, read = _call(field, name, path, x, params)
    _check_output(out, name, tuple(x.shape), source)
    if not np.all(np.isfinite(np.asarray(out))):
        raise ValueError(f"{name} returned non-finite values at x0 = {list(x0)}")
    traced = {k: jnp.asarray(v, dtype=jnp.float64) for k, v in params.items()}
    try:  # the pipeline traces it: NumPy calls or Python branches on the state fail there
        shape = jax.eval_shape(field, x, traced)
    except Exception as err:
        raise ValueError(
            f"{_where(err, path, field)}: {name} cannot be traced by JAX (write it with jax.numpy, no Python "
            f"branches on x or p): {_described(err)}"
        ) from None
    _check_output(shape, name, tuple(x.shape), source)
    try:  # the pipeline differentiates it (Jacobians, Floquet multipliers) and batches it (vmap)
        jax.eval_shape(jax.vmap(lambda y: jax.jvp(lambda v: field(v, traced), (y,), (y,))), x[None])
    except Exception as err:
        if "callback" in str(err).lower():
            raise ValueError(
                f"{_where(err, path, field)}: {name} calls jax.pure_callback (or another host callback), "
                "which JAX cannot differentiate or batch: write the field in jax.numpy, or give the callback "
                "a jax.custom_jvp and a vmap_method"
            ) from None
        raise ValueError(
            f"{_where(err, path, field)}: {name} cannot be differentiated and batched by JAX (jax.jvp, "
            f"jax.vmap): {_described(err)}"
        ) from None
    unknown = sorted(set(params) - read)
    if unknown:
        raise ValueError(
            f"unknown parameter {unknown[0]!r}: {name} reads only "
            f"{', '.join(repr(k) for k in sorted(read)) or 'no parameters'}"
        )
    return np.asarray(x0, dtype=float)


def hopf_record(point) -> dict:
    """The JSON record of a located Hopf point (λ in the units of the parameter):
    :func:`wingrock_jax.records.hopf_point_record` with the equilibrium ``x`` there."""
    return hopf_point_record(point.lam, point.period, point.frequency, point.lyapunov_coefficient, x=point.x)


def restartable_record(sp, hopf_x) -> dict:
    """A special point's record (:func:`wingrock_jax.records.special_point_record`) with what a
    restart from it needs, in the field's coordinates: ``x0`` (n,), its cycle's point at t = 0,
    and ``tangent`` (n + 2,), the branch's unit tangent there (dx0, dT, dλ), in the step norm's
    units. ``label`` follows once the document is whole (:func:`label_points`)."""
    record = special_point_record(sp)
    record["x0"] = [finite(float(v) + float(h)) for v, h in zip(sp.x0, hopf_x)]
    record["tangent"] = [finite(v) for v in sp.extra["tangent"]] if "tangent" in sp.extra else None
    return record


def periodic_record(branch, i: int, hopf_x=None) -> dict:
    """The record of the cycle branch ``branch`` born at Hopf point ``i`` (None: no small cycle
    converged there): its special points, points and end (:mod:`wingrock_jax.records`);
    ``hopf_x``: the equilibrium its states are measured from (None: the branch's
    ``metadata["hopf_equilibrium"]``)."""
    if branch is None:
        return {
            "from_hopf": i,
            "special_points": [],
            "points": [],
            **ending(Status.START_FAILED.message),
        }
    nontrivial = max_abs_multipliers(branch)
    meta = branch.metadata
    record = {
        "from_hopf": i,
        "special_points": [
            restartable_record(sp, meta["hopf_equilibrium"] if hopf_x is None else hopf_x)
            for sp in branch.special_points
        ],
        "points": [point_record(branch, k, nontrivial) for k in range(len(branch))],
        "max_trivial_multiplier_error": finite(branch.trivial_multiplier_error.max()),
        "max_integration_error": finite(np.nanmax(meta["integration_error"])),
        "unconfirmed": meta["unconfirmed"],
        **ending(max_points_note(branch.termination, len(branch))),
    }
    if "shooting" not in meta:  # a branch of the batch; the shooting stages' record says how they ran
        if "start" in meta:  # not for a restart (--from), which starts from a cycle of a branch
            record["start"] = dict(meta["start"])
        record["refinements"] = int(meta["refinements"])
        record["refined_from"] = [int(k) for k in meta["refined_from"]]
        record["doublings"] = int(meta["doublings"])
        amplitude, period = meta["first_cycle"]
        record["first_cycle"] = {"amplitude": amplitude, "period": period}
    return record


def member_record(result, parameter: str) -> dict:
    """``{"params", "equilibrium", "hopf", "hopf_not_located", "periodic"}`` of one
    :class:`FieldResult`."""
    return {
        "params": {k: v for k, v in result.params.items() if k != parameter},
        "equilibrium": {**result.equilibrium, **ending(result.equilibrium["termination"])},
        "hopf": [hopf_record(h) for h in result.hopf],
        "hopf_not_located": result.hopf_unlocated,
        "periodic": [periodic_record(b, i) for i, b in enumerate(result.branches)],
    }


def document(results, parameter: str, swept: bool) -> dict:
    """The JSON document ``{"parameter", "members": [member record, ...]}``, one member per
    parameter set (one without ``--sweep``, whose record's keys are also at the top level, where
    scripts read them)."""
    members = [member_record(r, parameter) for r in results]
    if swept:
        return {"parameter": parameter, "members": members}
    return {"parameter": parameter, **members[0], "members": members}


POINT_COLUMNS = ("param", "period", "stable", "max_abs_multiplier", "amplitude")  # of a periodic record's points


def csv_columns(members: list[dict]) -> list[str]:
    """The columns of :func:`write_points_csv`: ``member`` (its index in ``members``), its
    parameters ``p_NAME`` (the JSON's ``params``), ``branch`` (the index in its ``periodic``),
    ``from_hopf``, then the point's keys (:data:`POINT_COLUMNS`)."""
    names = list(members[0]["params"]) if members else []
    return ["member", *(f"p_{k}" for k in names), "branch", "from_hopf", *POINT_COLUMNS]


def write_points_csv(members: list[dict], path) -> None:
    """One row per point of every cycle branch of the member records (:func:`member_record`),
    in the JSON's values and the field's units: ``stable`` 1 or 0, an empty cell for null.
    Written atomically, with the command's other outputs or not at all."""
    import csv

    from ..outputs import atomic_file

    def cell(value):
        if value is None:
            return ""
        if isinstance(value, bool):
            return int(value)
        return repr(float(value)) if isinstance(value, float) else value

    with atomic_file(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(csv_columns(members))
        for m, record in enumerate(members):
            fixed = list(record["params"].values())
            for k, branch in enumerate(record["periodic"]):
                for point in branch["points"]:
                    row = [m, *fixed, k, branch["from_hopf"], *(point[c] for c in POINT_COLUMNS)]
                    writer.writerow([cell(v) for v in row])


def _ended_complete(termination: str) -> bool:
    """Whether a branch that ended so covered what it was asked to: its range, the period bound
    (``--max-period``), a return to its Hopf point, or another Hopf point reached (there its
    family of cycles ends)."""
    ends = (Status.PARAMETER_BOUND, Status.PERIOD_BOUND, Status.RETURNED, Status.REACHED_HOPF)
    return Status.of(termination) in ends


def incomplete_branches(members: list[dict]) -> list[dict]:
    """Every branch of the member records that ended before its range: ``{"member", "branch"
    ("equilibrium" or "periodic"), "index" (in the member's ``periodic``; None for the
    equilibrium), "param" (where it ended; None if it never started), "termination"}``."""
    out = []
    for m, record in enumerate(members):
        eq = record["equilibrium"]
        if not _ended_complete(eq["termination"]):
            out.append(
                {"member": m, "branch": "equilibrium", "index": None, "param": None, "termination": eq["termination"]}
            )
        for k, rec in enumerate(record["periodic"]):
            if not _ended_complete(rec["termination"]):
                end = rec["points"][-1]["param"] if rec["points"] else None
                out.append(
                    {"member": m, "branch": "periodic", "index": k, "param": end, "termination": rec["termination"]}
                )
    return out


def no_cycles(members: list[dict], lam_range, asked: bool) -> str | None:
    """Why no cycle was computed, when cycles were asked for and none was; else None.

    Cycles are asked for when a Hopf point was located (``continue`` follows the cycles born at
    each) or when ``--max-period`` or ``--switch`` was given. Computed: any cycle branch with a
    point, in any member."""
    located = [rec for record in members for rec in record["periodic"]]
    if any(rec["points"] for rec in located) or not (asked or located):
        return None
    if not located:
        lo, hi = lam_range
        ends = sorted({record["equilibrium"]["termination"] for record in members})
        return f"no Hopf point in [{lo:g}, {hi:g}] (the equilibrium branch: {'; '.join(ends)})"
    ends = sorted({rec["termination"] for rec in located})
    return f"no cycle branch started from {len(located)} Hopf point(s): {'; '.join(ends)}"


def summarise(doc: dict, lam_range, asked: bool) -> str | None:
    """Add the top-level ``"complete"``, ``"incomplete"`` (:func:`incomplete_branches`) and
    ``"no_cycles"`` (:func:`no_cycles`) to the document ``doc``; returns ``"no_cycles"``."""
    members = doc["members"]
    incomplete = incomplete_branches(members)
    doc["complete"] = not incomplete
    doc["incomplete"] = incomplete
    doc["no_cycles"] = no_cycles(members, lam_range, asked)
    return doc["no_cycles"]


def figure(results, parameter: str, lam_range, title: str):
    """The bifurcation diagram: max |x − x_H| of the cycles against the parameter."""
    from ..plotting import Quantity, bifurcation_figure

    quantity = Quantity("cycle amplitude max$_i$ |x$_i$ − x$_{H,i}$|", lambda period, peaks: peaks.max(axis=-1), 0.0)
    branches, labels = [], []
    for r in results:
        for b in r.branches:
            if b is not None:
                branches.append(b)
                labels.append(", ".join(f"{k}={v:g}" for k, v in r.params.items() if k != parameter))
    if not branches:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(6.4, 4.4), layout="constrained")
        ax = fig.subplots()
        ax.set_title(f"{title}: no cycles (no Hopf point in the range)", fontsize=10)
        ax.set_xlabel(parameter)
        ax.set_xlim(*lam_range)
        return fig
    colors = [f"C{k % 10}" for k in range(len(branches))] if len(branches) > 1 else None
    labelled = 1 < len(branches) <= 10  # a legend entry per curve while it stays readable
    return bifurcation_figure(
        branches,
        quantity,
        title=title,
        labels=labels if labelled else None,
        colors=colors,
        xlim=lam_range,
        xlabel=parameter,
        lam_unit="",
    )


def pipeline_of(inputs: dict, field, n: int):
    """The :func:`~wingrock_jax.field_pipeline` of the checked ``inputs`` (:func:`parse_inputs`)
    for ``field`` of ``n`` states, its programs stored under the field file's key."""
    from .._continuation import ContinuationOptions
    from .._field_sweep import field_pipeline

    lo, hi = inputs["range"]
    return field_pipeline(
        field,
        n,
        inputs["parameter"],
        lo,
        hi,
        phase=inputs["phase"],
        options=ContinuationOptions(**inputs["steps"]),
        store_key=field_store_key(inputs["path"], inputs["func"]),
    )


def run(args) -> int:
    inputs = parse_inputs(args)
    restart = inputs.get("restart")
    if restart is not None and restart["branch"] == "periodic":
        from .continue_restart import run_restart

        return run_restart(args, inputs)
    name, parameter, (lo, hi) = inputs["func"], inputs["parameter"], inputs["range"]
    with contextlib.redirect_stdout(sys.stderr):  # the field prints when it is traced: never into --json -
        field = load_field(inputs["path"], inputs["func"])
        first = {**inputs["params"], **{k: v[0] for k, v in inputs["axes"].items()}}
        x0 = probe_field(field, name, inputs["x0"], {**first, parameter: lo}, inputs["path"])
        from .._field_sweep import field_sweep
        from ..console import FIRST_RUN, progress

        grid = [dict(zip(inputs["axes"], combo)) for combo in itertools.product(*inputs["axes"].values())] or [{}]
        members = [{**inputs["params"], **g, parameter: lo} for g in grid]
        sets = f" for {len(members)} parameter sets" if len(members) > 1 else ""
        with progress(f"wingrock continue: equilibria, Hopf points and cycles{sets}{FIRST_RUN}", args.progress):
            pipeline = pipeline_of(inputs, field, len(x0))
            start = None if restart is None else (restart["z"], restart["tangent"])  # from a saved fold
            results = field_sweep(pipeline, members, x0, max_period=inputs["max_period"], start=start)
            doc = document(results, parameter, bool(inputs["axes"]))
            if inputs["switch"] is None:
                _by_multiple_shooting_where_lost(pipeline, results, doc["members"], inputs["max_period"])
            else:
                switched = _switch(pipeline, results, inputs["switch"], inputs["max_period"])
                for record, trees in zip(doc["members"], switched):
                    record["periodic"] = switched_records(trees)
                if not inputs["axes"]:  # the top level's view of the one member
                    doc["periodic"] = doc["members"][0]["periodic"]
    asked = inputs["switch"] is not None or math.isfinite(inputs["max_period"])
    why_none = summarise(doc, (lo, hi), asked)
    label_points(doc)
    if restart is not None:
        doc["restarted_from"] = restarted_from(restart)
    doc["inputs"] = saved_inputs(inputs, x0)
    write_json(doc, args.json)
    if args.csv:
        write_points_csv(doc["members"], args.csv)
    if args.plot:
        from ..outputs import save_figure

        save_figure(figure(results, parameter, (lo, hi), f"{Path(inputs['path']).name}:{name}"), args.plot)
    if args.json != "-":
        _print_table(results, parameter, tuple(inputs["axes"]), doc["members"])
        if inputs["switch"] is not None:
            _print_switched(doc["members"], parameter)
    if all(r.equilibrium["count"] == 0 for r in results):  # valid input, but nothing to continue
        guess = ", ".join(f"{float(v):g}" for v in x0)
        print(
            f"wingrock continue: failed: no equilibrium converged from x0 = [{guess}] at {parameter} = {lo:g}",
            file=sys.stderr,
        )
        return 1
    if why_none is not None:
        print(f"wingrock continue: no cycles: {why_none}", file=sys.stderr)
        return 1
    return 0


def _print_table(results, parameter: str, swept: tuple, members: list[dict]) -> None:
    """Hopf and special points, one row each, labelled by the swept parameters' values, each
    special point with its ``label`` in the document ``members`` where the records are the
    branches of ``results`` (with ``--switch`` the switched lines that follow give them)."""
    from rich import box
    from rich.markup import escape
    from rich.table import Table

    from ..console import console

    table = Table(
        title=f"Hopf points and special points of the cycles, in {parameter}",
        box=box.SIMPLE_HEAD,
        padding=(0, 1),
        pad_edge=False,
    )
    for col in ("params", "label", "type", parameter, "period", "status / end"):
        table.add_column(escape(col), no_wrap=True)
    for r, member in list(zip(results, members))[:40]:
        label = ", ".join(f"{k}={r.params[k]:g}" for k in swept) or "-"
        for fold in member["equilibrium"]["folds"]:  # the equilibria's (labelled, for a restart)
            if fold["label"] is not None:
                table.add_row(
                    label, str(fold["label"]), "fold (equilibria)", f"{fold['param']:.9g}", "-", fold["status"]
                )
        if not r.hopf:
            table.add_row(label, "", "-", "-", "-", f"no Hopf point ({r.equilibrium['termination']})")
        for j, (h, b) in enumerate(zip(r.hopf, r.branches)):
            table.add_row(
                label, "", f"hopf ({h.criticality[:5]})", f"{float(h.lam):.9g}", f"{float(h.period):.9g}", "converged"
            )
            saved = member["periodic"][j]["special_points"] if j < len(member["periodic"]) else []
            points = b.special_points if b is not None else []
            labels = [str(sp["label"]) for sp in saved] if len(saved) == len(points) else [""] * len(points)
            for sp, number in zip(points, labels):
                table.add_row(label, number, sp.kind, f"{sp.lam:.9g}", f"{sp.period:.9g}", sp.status)
            end = max_points_note(b.termination, len(b)) if b is not None else "no start"
            table.add_row(label, "", "end", "", "", end)
    console().print(table)
    if len(results) > 40:
        console().print(f"... {len(results) - 40} more parameter sets (use --json for all)")


def _by_multiple_shooting_where_lost(pipeline, results, members: list[dict], max_period: float) -> None:
    """Every cycle branch that single shooting could not carry on (it lost accuracy after its
    doublings of the resolution, or ran out of points or steps on an ill-conditioned shooting
    map: :func:`~wingrock_jax._field_sweep.needs_multiple_shooting`), continued again from its
    Hopf point by :func:`~wingrock_jax.field_switching.switched_cycles` at depth 0 (single
    shooting while the shooting map is well conditioned, then multiple shooting, the resolution
    raised where a point needs it): its branch in ``results`` and its record in ``members``
    replaced, the record with its ``shooting`` stages (as ``--switch 0`` writes it). The other
    branches are not computed again."""
    import dataclasses

    from .._field_sweep import needs_multiple_shooting
    from ..field_switching import switched_cycles

    for record, result in zip(members, results):
        lost = [i for i, b in enumerate(result.branches) if needs_multiple_shooting(b)]
        if not lost:
            continue
        only_lost = dataclasses.replace(
            result, branches=[b if i in lost else None for i, b in enumerate(result.branches)]
        )
        trees = switched_cycles(pipeline, only_lost, depth=0, max_period=max_period)
        records = switched_records(trees)  # depth 0: one record per Hopf point, in order
        for i in lost:
            if trees[i]:
                record["periodic"][i] = records[i]
                result.branches[i] = trees[i][0].branch


def _switch(pipeline, results, depth: int, max_period: float) -> list:
    """Per member, per Hopf point: the cycles and the branches switched from them (``--switch``)."""
    from ..field_switching import switched_cycles

    return [switched_cycles(pipeline, r, depth=depth, max_period=max_period) for r in results]


def switched_records(trees) -> list[dict]:
    """The ``periodic`` records with ``--switch``: per Hopf point its cycles, then every branch
    switched from them, each with ``parent`` (index in this list; None for the cycles of a Hopf
    point), ``from`` (``{"kind", "param", "period"}`` of the point it left) and ``shooting``
    (one ``{"method", "segments", "first_point", "last_point", "ended"}`` per stage)."""
    out = []
    for i, tree in enumerate(trees):
        if not tree:  # no small cycle converged next to this Hopf point
            out.append({**periodic_record(None, i), "parent": None, "from": None, "shooting": []})
        base = len(out)
        for cycle in tree:
            b = cycle.branch
            hopf_x = tree[0].branch.metadata["hopf_equilibrium"]  # the root's, which its children share
            record = periodic_record(b, i, hopf_x) if len(b) else {**periodic_record(None, i), **ending(b.termination)}
            parent, origin = b.metadata.get("parent"), b.metadata.get("origin")
            record["parent"] = None if parent is None else base + parent
            record["from"] = (
                None
                if origin is None
                else {"kind": origin["type"], "param": finite(origin["param"]), "period": finite(origin["period"])}
            )
            record["shooting"] = [
                {k: st[k] for k in ("method", "segments", "first_point", "last_point", "ended")}
                for st in b.metadata["shooting"]
            ]
            out.append(record)
    return out


def _print_switched(records, parameter: str) -> None:
    """One line per switched branch: where it came from, its special points and its end."""
    from rich.markup import escape

    from ..console import console

    for m, member in enumerate(records):
        for k, rec in enumerate(member["periodic"]):
            came = (
                "from its Hopf point"
                if rec["from"] is None
                else (
                    f"from branch {rec['parent']}'s {rec['from']['kind']} at {parameter} = {rec['from']['param']:.9g}"
                )
            )
            points = ", ".join(
                f"[{sp['label']}] {sp['kind']} {sp['param']:.9g} ({sp['status']})"
                for sp in rec["special_points"]
                if sp["param"] is not None
            )
            shooting = "+".join(f"{st['method']}({st['segments']})" for st in rec["shooting"])
            label = f"member {m} " if len(records) > 1 else ""
            console().print(
                escape(
                    f"{label}branch {k} {came}: {points or 'no special points'}; {shooting} shooting; "
                    f"{rec['termination']}"
                )
            )
