"""The exception of a computation that failed on valid input.

:class:`SolverError` is a ``ValueError`` (so code that caught ``ValueError`` still works), but
it means "the solver did not converge", not "bad input": the CLI reports it as
``wingrock CMD: solver failed: ...`` with exit code 1, where bad input gets exit code 2.
"""


class SolverError(ValueError):
    """A solve that did not converge (Newton, a start near the Hopf point, a Hopf point).

    A ``ValueError``, so code that caught ``ValueError`` still works; its message names what
    failed and the option that may fix it. The command line reports it with exit code 1, where
    bad input gets exit code 2.
    """
