"""pinbal's box-DDP against Crocoddyl's SolverBoxFDDP on the same balance problems.

Both solvers start from the same trajectory and solve the same problem (pinbal/testing/crocoddyl_reference.py
builds it in Crocoddyl); one solve each. The initial trajectory is the rollout of pinbal's LQR
closed loop ("lqr"), or, for the last case, of the closed-loop optimal policy of the 17.5 N s
optimum (found by pinbal's solve_push, not timed), which is how pinbal's push ladder reaches the
20 N s balancing optimum ("17.5 policy"): from the LQR guess a single solve starts falling.
Both final trajectories are scored with pinbal's problem.cost.

    python bench/solve_vs_crocoddyl.py [--repeats 3] [--max-iterations 300]

Times are the median over the repeats (pinbal's and Crocoddyl's interleaved) of one solve call
(pinbal: solve(problem, guess); Crocoddyl: SolverBoxFDDP construction + solve), wall time by
time.perf_counter and, for a loaded machine, CPU time by time.process_time. Problem
construction is not timed, nor is loading pinbal's compiled backward pass (one untimed solve first).
"""
from __future__ import annotations

import argparse
import statistics
import time

from pinbal.control.optimize import lqr_guess, policy_guess, solve_push
from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import falls
from pinbal.model.body import load_body
from pinbal.settings import BalanceSettings
from pinbal.solvers.boxddp import rollout, solve
from pinbal.testing import crocoddyl_reference

CASES = (("two_link", 15.0, "lqr"), ("two_link", 20.0, "lqr"), ("four_link", 10.0, "lqr"),
         ("two_link", 20.0, "17.5 policy"))
TOLERANCE = 1e-9


def timed_pair(first, second, repeats: int):
    """Median wall (perf_counter) and CPU (process_time) seconds of each of two calls, the
    repeats interleaved so that a load change on the machine hits both alike."""
    wall, cpu, results = ([], []), ([], []), [None, None]
    for _ in range(repeats):
        for j, function in enumerate((first, second)):
            start, start_cpu = time.perf_counter(), time.process_time()
            results[j] = function()
            wall[j].append(time.perf_counter() - start)
            cpu[j].append(time.process_time() - start_cpu)
    return [(statistics.median(wall[j]), statistics.median(cpu[j]), results[j]) for j in range(2)]


def initial_guess(problem: BalanceProblem, seed: str):
    if seed == "lqr":
        return lqr_guess(problem)
    neighbour = float(seed.split()[0])
    return policy_guess(solve_push(problem.body, neighbour).solution)


def run_case(name: str, push: float, seed: str, repeats: int, max_iterations: int) -> list[dict]:
    problem = BalanceProblem(load_body(name), push=push)
    guess = initial_guess(problem, seed)
    xs0, us0 = rollout(problem, guess)
    reference = crocoddyl_reference.build(problem)
    (t_pin, cpu_pin, ours), (t_croc, cpu_croc, theirs) = timed_pair(
        lambda: solve(problem, guess, max_iterations=max_iterations, tolerance=TOLERANCE),
        lambda: crocoddyl_reference.solve(reference, xs0, us0, max_iterations=max_iterations, th_stop=TOLERANCE),
        repeats,
    )
    label = f"{name} {push:g} N s, {seed}"
    rows = []
    for solver, seconds, cpu, result in (("pinbal", t_pin, cpu_pin, ours), ("crocoddyl", t_croc, cpu_croc, theirs)):
        rows.append(dict(
            problem=label, solver=solver, seconds=seconds, cpu=cpu, iterations=result.iterations,
            per_iteration=seconds / max(result.iterations, 1), cost=problem.cost(result.xs, result.us),
            converged=result.converged, falls=falls(problem.body, result.xs),
        ))
    rows[1]["own_cost"] = theirs.cost
    rows[0]["guess_cost"] = problem.cost(xs0, us0)
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--max-iterations", type=int, default=300)
    args = parser.parse_args(argv)
    header = (f"{'problem':<32} {'solver':<10} {'s/solve':>9} {'cpu s':>9} {'iters':>6} {'ms/iter':>9} "
              f"{'final cost':>20} {'status':<10} {'falls':<5}")
    print(f"median of {args.repeats} solves, at most {args.max_iterations} iterations, "
          f"tolerance {TOLERANCE:g}; cost = pinbal's problem.cost of each final trajectory")
    print(header)
    print("-" * len(header))
    # box-DDP's backward pass is compiled (numba, cached on disk): load it before the timed calls
    solve(BalanceProblem(load_body("one_link"), 5.0, BalanceSettings(horizon=0.1)), max_iterations=1)
    summaries = []
    for name, push, seed in CASES:
        rows = run_case(name, push, seed, args.repeats, args.max_iterations)
        for row in rows:
            status = "converged" if row["converged"] else "iter limit"
            print(f"{row['problem']:<32} {row['solver']:<10} {row['seconds']:>9.4f} {row['cpu']:>9.4f} {row['iterations']:>6d} "
                  f"{1e3 * row['per_iteration']:>9.3f} {row['cost']:>20.12g} {status:<10} {str(row['falls']):<5}")
        pin, croc = rows
        summaries.append((pin["problem"], pin["seconds"] / croc["seconds"], pin["per_iteration"] / croc["per_iteration"],
                          (pin["cost"] - croc["cost"]) / abs(croc["cost"]), pin["guess_cost"],
                          abs(croc["own_cost"] - croc["cost"]) / abs(croc["cost"])))
    print()
    print(f"{'problem':<32} {'pinbal/croc per solve':>22} {'per iteration':>14} {'cost (pin-croc)/croc':>21} "
          f"{'guess cost':>14} {'croc own-cost err':>18}")
    for label, ratio_solve, ratio_iter, cost_gap, guess_cost, own in summaries:
        print(f"{label:<32} {ratio_solve:>22.2f} {ratio_iter:>14.2f} {cost_gap:>21.3e} {guess_cost:>14.6g} {own:>18.1e}")


if __name__ == "__main__":
    main()
