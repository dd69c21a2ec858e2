"""Reading and replacing one named scalar parameter in a user's parameter pytree.

Parameters may be an ``equinox.Module`` (or any dataclass-like pytree with attributes), a
``NamedTuple`` or a ``dict``; the continuation parameter is named by a string.
"""

import equinox as eqx
import jax.numpy as jnp


def get_param(params, name: str):
    """The leaf called ``name`` of ``params``."""
    if isinstance(params, dict):
        return params[name]
    return getattr(params, name)


def set_param(params, name: str, value):
    """A copy of ``params`` with the leaf ``name`` replaced by ``value`` (traceable)."""
    if isinstance(params, dict):
        return {**params, name: value}
    if hasattr(params, "_replace"):  # NamedTuple
        return params._replace(**{name: value})
    return eqx.tree_at(lambda p: getattr(p, name), params, value)


def set_params(params, values: dict):
    """A copy of ``params`` with every leaf named in ``values`` replaced (traceable)."""
    for name, value in values.items():
        params = set_param(params, name, value)
    return params


def set_one_of(params, names: tuple[str, ...], index, value):
    """A copy of ``params`` with the leaf ``names[index]`` replaced by ``value``, where ``index``
    may be traced: one compiled program serves every leaf of ``names``."""
    return set_params(params, {k: jnp.where(index == i, value, get_param(params, k)) for i, k in enumerate(names)})


def check_param_name(params, name: str) -> None:
    """``ValueError`` naming the valid choices if ``params`` has no scalar leaf ``name``."""
    try:
        get_param(params, name)
    except (KeyError, AttributeError):
        if isinstance(params, dict):
            names = list(params)
        elif hasattr(params, "_fields"):
            names = list(params._fields)
        else:
            names = [f for f in getattr(params, "__dataclass_fields__", {})]
        raise ValueError(f"parameter must be one of {', '.join(names)}, got {name!r}") from None


def selected_values(params, names) -> dict:
    """{name: value} of the named scalar leaves of ``params``; ``ValueError`` naming a leaf that
    ``params`` does not have."""
    for k in names:
        try:
            check_param_name(params, k)
        except ValueError:
            raise ValueError(f"leaves must name fields of {type(params).__name__}, got {k!r}") from None
    return {k: get_param(params, k) for k in names}
