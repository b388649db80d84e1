"""A trajectory library and its policy: optimal trajectories for a grid of pushes, and one
time-invariant controller u(x) built from all of them, tried on a push the grid does not hold.

    python examples/library_policy.py

The library (``pinbal.study.library``): the grid 5, 10, 15 N s forward on the two-link body, solved by
the continuation ladder, then one exchange sweep between neighbours. The policy applies, at each
state x, the local linear law u_i + K_i (x - x_i) of the library's nearest knot x_i.
"""
from __future__ import annotations

import pinbal
from pinbal.control.simulate import simulate
from pinbal.study.library import LibraryPolicy, build_library, grid_pushes

SETTINGS = pinbal.BalanceSettings(grid_step=5.0, largest_push=15.0, random_starts=0, max_sweeps=1)
PUSH = 12.5  # N s: between the grid's 10 and 15


def main() -> None:
    body = pinbal.load_body("two_link")
    library = build_library(body, grid_pushes(1, SETTINGS), SETTINGS)
    for push, entry in sorted(library.entries.items()):
        print(f"library: {push:+g} N s, plan cost {entry.solution.cost:.4f} ({entry.seed})")
    policy = LibraryPolicy(body, [entry.solution for entry in library.entries.values()])
    problem = pinbal.BalanceProblem(body, PUSH, SETTINGS)
    closed_loop = simulate(problem.dynamics, problem.x0, policy, problem.horizon)
    optimum = pinbal.solve_push(body, PUSH, SETTINGS).solution
    print(f"policy at {PUSH:+g} N s: {'falls' if closed_loop.falls else 'balances'}, "
          f"cost {problem.cost(closed_loop.xs, closed_loop.tau):.4f}, its own optimum {optimum.cost:.4f}")


if __name__ == "__main__":
    main()
