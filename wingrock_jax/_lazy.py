"""Public names that load on first use, listed once.

A package lists its public names as explicit imports, ``from ._module import name as name``,
inside an ``if TYPE_CHECKING:`` block of its ``__init__.py``: type checkers and IDEs read them
there, while at run time nothing is imported until a name is used (PEP 562), so importing the
package and the command line's ``--help`` do not wait for JAX. :func:`attach` gives the package its
module ``__getattr__`` and ``__dir__``, whose table is that block, read from the source on the
first use of a name, ``__all__`` or ``dir()``. The package calls it in the block's ``else:``, so
that type checkers, which take the block as run, see no module ``__getattr__`` (with one, any
attribute would pass) and flag a name the package does not export.
"""

import functools
import importlib
import sys
from pathlib import Path


def exports(package: str, init_file: str) -> dict[str, str]:
    """The public names of ``package`` and the modules that define them.

    **Arguments:**
    - ``package``: the package's dotted name (``"wingrock_jax"``).
    - ``init_file``: the path of its ``__init__.py``.

    **Returns:** ``{name: defining module's dotted name}``, in the order of the block.

    **Raises:** ``ImportError`` when the ``if TYPE_CHECKING:`` block is missing or holds anything
    but ``from .module import name as name``."""
    import ast  # here, not at the top: only the first use of a name pays for it

    tree = ast.parse(Path(init_file).read_text(), init_file)
    blocks = [n for n in tree.body if isinstance(n, ast.If) and ast.unparse(n.test) == "TYPE_CHECKING"]
    if len(blocks) != 1:
        raise ImportError(f"{init_file}: its public names must be listed in one `if TYPE_CHECKING:` block")
    table = {}
    for node in blocks[0].body:
        if not (
            isinstance(node, ast.ImportFrom)
            and node.level == 1
            and node.module
            and all(alias.asname == alias.name for alias in node.names)
        ):
            raise ImportError(
                f"{init_file}:{node.lineno}: the TYPE_CHECKING block holds only `from .module import name as name`"
            )
        for alias in node.names:
            table[alias.name] = f"{package}.{node.module}"
    return table


def attach(package: str, init_file: str):
    """The module ``__getattr__`` and ``__dir__`` of ``package`` (PEP 562).

    **Arguments:**
    - ``package``: the package's dotted name, its ``__name__``.
    - ``init_file``: the path of its ``__init__.py``, its ``__file__``.

    **Returns:** ``(__getattr__, __dir__)``. ``__getattr__`` gives a public name (imported from
    its module on first use, then kept in the package), ``__all__`` (the public names, sorted) or
    a submodule (``wingrock_jax.wingrock``); ``__dir__`` gives the public names, sorted."""
    table = functools.cache(lambda: exports(package, init_file))

    def __getattr__(name: str):
        if name == "__all__":
            value = sorted(table())
        elif name.startswith("__"):  # a tool's probe (``__wrapped__``, ``__version__``): no submodule
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        elif name in table():
            value = getattr(importlib.import_module(table()[name]), name)
        else:
            try:
                return importlib.import_module(f"{package}.{name}")
            except ModuleNotFoundError as err:
                if err.name != f"{package}.{name}":
                    raise  # a module the submodule needs is missing
                raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(table())

    return __getattr__, __dir__
