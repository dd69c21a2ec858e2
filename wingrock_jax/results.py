"""The one enumeration of outcomes: why a branch ended, how a solve or a located point ended.

Every outcome the package reports is a :class:`Status` (an ``IntEnum``, so compiled programs
carry it as an int32 array): the continuation's termination reasons, the Newton solver's
results (:mod:`wingrock_jax.roots`), the status of a special point and of a whole branch
computation. ``Status(code).message`` is the sentence reported to users (one table, below);
``Status(code).label`` the short string of JSON records ("converged", "guess", "inaccurate").
"""

import enum


class Status(enum.IntEnum):
    """Why a branch ended, how a solve ended, or what a special point is.

    An ``IntEnum``: compiled programs carry it as an int32 array, ``Status(code)`` reads it
    back. ``message`` is the sentence reported to users, ``label`` the short string of JSON
    records (``"converged"``, ``"guess"``); the table of every value is on the status reference
    page.
    """

    # a continuation's termination (RawBranch.status)
    RUNNING = 0
    MAX_POINTS = 1
    PARAMETER_BOUND = 2
    STEP_COLLAPSE_NEWTON = 3
    STEP_COLLAPSE_TURN = 4
    USER_STOP = 5
    NON_FINITE = 6
    MAX_ATTEMPTS = 7
    PERIOD_BOUND = 8
    RETURNED = 9
    INACCURATE = 10
    # a solve (newton.Solution.result) or a located point
    CONVERGED = 11
    MAX_STEPS = 12
    SOLVE_NON_FINITE = 13
    MOVED = 14
    GUESS = 15
    # a whole branch computation from a Hopf guess
    HOPF_FAILED = 16
    START_FAILED = 17
    # a continuation's termination, added after the others (codes are stored in programs)
    INACCURATE_MULTIPLIER = 18
    # how a cycle branch of several shooting stages ended (:mod:`wingrock_jax.cycle_branches`),
    # and an equilibrium branch that never started
    CONDITIONING_BOUND = 19
    UNDER_RESOLVED = 20
    NO_EQUILIBRIUM = 21
    # where a simulation from rest ended (``wingrock orbit``)
    AT_REST = 22
    NO_ATTRACTOR = 23
    # a Hopf point computed in one program whose result is not finite (a record's status)
    HOPF_NOT_LOCATED = 24
    # a branch of cycles whose orbit shrank onto an equilibrium other than its own
    REACHED_HOPF = 25

    @property
    def message(self) -> str:
        """The sentence reported to users, e.g. "parameter bound reached"."""
        return _MESSAGES[self]

    def ended(self, points: int, flag: str | None = None) -> str:
        """The termination sentence of a branch: :attr:`message`, with the number of points used
        where the capacity ended it.

        **Arguments:**
        - ``points``: the number of accepted points of the branch.
        - ``flag``: the option that raises the capacity (e.g. ``"--max-points"``), named in the
          sentence where the capacity ended the branch; ``None`` for none.

        **Returns:** the sentence (a ``str``).
        """
        if self == Status.MAX_POINTS:
            return f"{self.message} ({points} points used{f'; raise {flag}' if flag else ''})"
        return self.message

    @property
    def label(self) -> str:
        """The short name in records: e.g. "converged", "guess", "inaccurate"."""
        return self.name.lower()

    @classmethod
    def of(cls, text: str) -> "Status":
        """The Status whose :attr:`message` ``text`` is, or starts; the longest message wins.

        **Arguments:** ``text``: a termination sentence, perhaps with a note after it
        ("maximum number of points reached (400 points used)").

        **Returns:** the :class:`Status`.

        **Raises:** ``ValueError`` for a sentence that is no Status (every stop reason the
        package reports is one)."""
        matches = [s for s in cls if text.startswith(s.message)]
        if not matches:
            raise ValueError(f"text must start with a Status message, got {text!r}")
        return max(matches, key=lambda s: len(s.message))


_MESSAGES = {
    Status.RUNNING: "running",
    Status.MAX_POINTS: "maximum number of points reached",
    Status.PARAMETER_BOUND: "parameter bound reached",
    Status.STEP_COLLAPSE_NEWTON: "step size collapsed: Newton corrector failed to converge",
    Status.STEP_COLLAPSE_TURN: "step size collapsed: tangent kept turning too sharply",
    Status.USER_STOP: "stop condition met",
    Status.NON_FINITE: "step size collapsed: non-finite residual (the integrator or a linear solve failed)",
    Status.MAX_ATTEMPTS: "maximum number of step attempts reached",
    Status.PERIOD_BOUND: "period bound reached",
    Status.RETURNED: "returned to its Hopf point: the orbit shrank back to its equilibrium, at the Hopf period",
    Status.INACCURATE: "accuracy lost: integration error above tolerance (raise the integrator's resolution)",
    Status.CONVERGED: "converged",
    Status.MAX_STEPS: "Newton did not converge within max_steps iterations",
    Status.SOLVE_NON_FINITE: "Newton met a non-finite value (the integrator or a linear solve failed)",
    Status.MOVED: "the solve moved to another root (the orbit's size or period changed by more than max_move "
    "relative to the guess); step from a nearer point",
    Status.GUESS: "bracketed only: its test function was not located",
    Status.HOPF_FAILED: "Hopf point not located from the shared guess",
    Status.START_FAILED: "no small cycle converged near the Hopf point",
    Status.INACCURATE_MULTIPLIER: "accuracy lost: the trivial Floquet multiplier is off 1 by more than its "
    "tolerance (the monodromy matrix is inaccurate; raise the integrator's resolution)",
    Status.CONDITIONING_BOUND: "shooting conditioning bound reached (no finer partition of the period, or the "
    "stage limit)",
    Status.UNDER_RESOLVED: "integration error above tolerance (the stage limit)",
    Status.NO_EQUILIBRIUM: "no equilibrium converged from x0 at the start of the range",
    Status.AT_REST: "settled at rest",
    Status.NO_ATTRACTOR: "the simulation ended near the rest state, which is unstable here: no attractor found; "
    "try a larger perturbation",
    Status.HOPF_NOT_LOCATED: "failed: the Hopf point was not located (non-finite result)",
    Status.REACHED_HOPF: "reached another Hopf point: the orbit shrank onto an equilibrium other than its own",
}

MESSAGES = tuple(Status(i).message for i in range(len(Status)))  # by code, for eqx.branched_error_if

__all__ = ["MESSAGES", "Status"]
