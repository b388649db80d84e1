"""The solvers' errors: a numerical method that could not produce its answer.

Generic (no pinbal, no robotics). Each derives from SolverError, itself an ArithmeticError.
"""


class SolverError(ArithmeticError):
    """A numerical method failed; the message says which and why."""


class BoxQPNotSolved(SolverError):
    """The box-constrained QP solver (proxsuite) did not reach its precision."""


class ComplementarityInfeasible(SolverError):
    """A linear complementarity problem (e.g. a set of unilateral stops) has no solution."""


class NonFiniteInput(SolverError):
    """A problem's data hold NaN or infinity."""
