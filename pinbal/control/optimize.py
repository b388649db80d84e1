"""Optimal balance for one push that escapes DDP's falling local minima.

A single cold-started DDP falls into local minima for large pushes (a falling solution at
17.5 N s next to a balancing hip strategy, on the two-link body). ``solve_push`` climbs a ladder
of pushes (the settings' grid, the paper's 2.5 N s, in the push's direction, up to the push). At
each rung it screens several initial guesses for ``settings.screen_iterations`` iterations and
refines every one that does not fall (the cheapest when all fall), keeping the best:

- the closed-loop rollout of the previous rung's optimal feedback law (continuation in push size),
- the previous rung's states and controls as a multiple-shooting start (``states_guess``: box-DDP
  keeps the states and closes their gaps, so the balanced shape of the neighbour's motion seeds
  the solve without first falling),
- the LQR closed loop (the natural cold start),
- the LQR plan on the linearised model as a multiple-shooting start (``lqr_plan_guess``: it never
  tips over, so its states are a balanced shape; the direct-transcription oracle of the tests
  starts from it too), screened twice: from the augmented Lagrangian's usual first penalty and
  from a stiff one (STIFF_PENALTY; the first penalty steers which local optimum a solve reaches:
  on the four-link half foot at +17.5 N s the stiff start reaches the oracle's optimum, 90.3185,
  the usual one another, 91.6604),
- for every joint and both signs, a saturated torque pulse of PULSE_SECONDS followed by the LQR
  (seeds that open strategies LQR never tries, e.g. a hip flexion), screened only when the two
  above fall and the step can no longer be halved,
- last, when the best seed above stands but breaks the bounds, the neighbour's states solved again
  from stiff first penalties without its multipliers (``best_of``: near a strategy's limit a soft
  start leaves the bounds for a cheaper plan that breaks them, and does not come back).

The rung's best feasible balance is then polished by ``shift_polish``: a bound met at a single
knot pins a plan to that knot, and the neighbouring knots hold separate local optima that no
seed above reaches (four-link half foot, -25 N s: the knee struck straight against its stop at
knot 26 costs 250.3239, at 25 the oracle's 248.2011, at 24 247.7245); the polish walks the plan
one knot at a time while that is cheaper. The next rung's neighbour guesses come from the plan
before the polish, so the ladder's path (its halvings, its limit) is the one without it: a
polished plan's basin is narrower in the push (measured: from the polished -23.75 plan, the
states guess at -24.375 still falls after the screening iterations, and balances when refined).

Beyond a rung without a plan (it falls, or no candidate keeps the bounds), the ladder assumes
that no larger push in that direction has one either: the set of states a body can recover from
is taken as star-shaped along the push (true of a linear model with convex bounds; the
direct-transcription oracle found no exception on the paper's grid). Such rungs get a cheap
search (``beyond_limit``): the neighbour's two guesses and the LQR plan, screened, and the best
refined for ``settings.falling_iterations``; a balance found there is still reported as one.

Every solve keeps the joint bounds as constraints (``pinbal.solvers.augmented_lagrangian``); the
neighbour's guesses also carry the previous rung's multipliers and penalty. Candidates rank by
``rank``: balanced before falling, feasible (bounds met to FEASIBLE rad, no gap left) before
not, then cost.

The screens of a rung, and its refines, are independent solves of one problem: each set is solved
as one batch (``warm_solves``, ``pinbal.solvers.augmented_lagrangian.solve_constrained_batch``),
or, given a pool (``pinbal.control.solve_pool``: ``pinbal solve --jobs``), shared with forked workers;
every solution is the same as alone.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable, Iterator

import numpy as np

from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import falls
from pinbal.control.solve_pool import SolvePool, solve_pool
from pinbal.model.body import Body
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.solvers.augmented_lagrangian import solve_constrained, solve_constrained_batch, violation
from pinbal.solvers.boxddp import Callback, Guess, Solution

PULSE_SECONDS = 0.1
MAX_HALVINGS = 3
FEASIBLE = 1e-6  # rad: the largest bound violation of an accepted plan
STIFF_PENALTY = 1e3  # the stiff start of the LQR plan's second screen
NEIGHBOUR_STIFF_PENALTIES = (STIFF_PENALTY, 10 * STIFF_PENALTY)  # the last seed's starts (``best_of``)
SHIFT_PENALTY = 1e5  # the first penalty of a shifted plan's solve (``shift_polish``)
IMPROVEMENT = 1e-6  # relative: a shifted plan replaces the best when cheaper by more (the solves' noise)


@dataclass(frozen=True)
class Optimum:
    """The best solution of the last rung of ``solve_push``'s ladder, with the rung's problem."""

    problem: BalanceProblem
    solution: Solution
    seed: str  # which initial guess won at the last rung
    solves: int  # DDP runs in all


def lqr_guess(problem: BalanceProblem) -> Guess:
    """The LQR closed loop u = -G x as a guess (its rollout on the nonlinear model)."""
    n_steps, n = problem.horizon, problem.body.nq
    gains = np.broadcast_to(-problem.lqr.gain, (n_steps, n, 2 * n))
    return Guess(us=np.zeros((n_steps, n)), xs=np.zeros((n_steps + 1, 2 * n)), K=gains)


def lqr_plan_guess(problem: BalanceProblem) -> Guess:
    """States x_{i+1} = (A - B G) x_i of the LQR on the model linearised at upright, controls
    clip(-G x_i): a multiple-shooting start."""
    lqr, n_steps = problem.lqr, problem.horizon
    xs = np.empty((n_steps + 1, len(problem.x0)))
    xs[0] = problem.x0
    closed_loop = lqr.A - lqr.B @ lqr.gain
    for i in range(n_steps):
        xs[i + 1] = closed_loop @ xs[i]
    return Guess(us=np.clip(-xs[:-1] @ lqr.gain.T, problem.u_lower, problem.u_upper), xs=xs)


def pulse_guess(problem: BalanceProblem, joint: int, sign: float) -> Guess:
    """Saturated torque on one joint for PULSE_SECONDS, then the LQR."""
    base = lqr_guess(problem)
    pulse = int(round(PULSE_SECONDS / problem.dt))
    us, gains = base.us.copy(), base.K.copy()
    us[:pulse, joint] = sign * problem.body.tau_limit[joint]
    gains[:pulse] = 0.0
    return Guess(us=us, xs=base.xs, K=gains)


def policy_guess(solution: Solution) -> Guess:
    """The closed-loop rollout of a neighbour's optimal feedback law."""
    return Guess(us=solution.us, xs=solution.xs, K=solution.K)


def states_guess(solution: Solution) -> Guess:
    """A neighbour's states and controls as a multiple-shooting start (its gaps closed by the
    solve); for a solution with gaps, the same solve resumed."""
    return Guess(us=solution.us, xs=solution.xs)


def shifted_guess(problem: BalanceProblem, solution: Solution, knots: int) -> Guess:
    """A plan ``knots`` knots earlier (> 0) or later (< 0) as a multiple-shooting start:
    x'_i = x_{clip(i + k)}, u'_i = u_{clip(i + k)} (indices clipped to the horizon), x'_0 = x0."""
    n_steps = problem.horizon
    xs = solution.xs[np.clip(np.arange(n_steps + 1) + knots, 0, n_steps)]
    xs[0] = problem.x0
    return Guess(us=solution.us[np.clip(np.arange(n_steps) + knots, 0, n_steps - 1)], xs=xs)


def meets_a_bound(problem: BalanceProblem, solution: Solution) -> bool:
    """Whether the plan meets one of its joint bounds (within FEASIBLE rad) at some knot."""
    c = problem.constraints(solution.xs, solution.us)
    return bool(np.max(np.where(np.isfinite(c), c, -np.inf), initial=-np.inf) > -FEASIBLE)


def shift_polish(
    problem: BalanceProblem, best: Solution, watch: Watch | None = None, pool: SolvePool | None = None,
) -> tuple[Solution, int, int]:
    """Walk the timing of a feasible balanced plan's contacts with the bounds, one knot at a time.

    A bound met at a single knot (on the four-link body, the knee struck straight against its
    stop while the hip meets its own) pins the plan to that knot: each neighbouring knot is a
    separate local optimum, and a solve started near one stays there. The walk solves the plan
    shifted one knot earlier (``shifted_guess``), from the stiff first penalty SHIFT_PENALTY (a
    soft one lets the penalty's growth choose the knot again) and, while that is cheaper, shifts
    again; if the first step is not cheaper, it walks later instead. A plan that falls or
    breaks a bound, or meets none (nothing pins it to a knot), is returned as it is. Returns the
    best plan, its shift in knots and the number of the walk's solves. With a ``pool`` that shares
    its batches, the first steps of both directions are solved together (the later one is unused
    when the walk goes earlier)."""
    shift, solves = 0, 0
    if any(rank(problem, best)[:2]) or not meets_a_bound(problem, best):
        return best, shift, solves
    iterations = problem.settings.refine_iterations

    def callback(step: int):
        return _watched(watch, f"polishing: the plan shifted {shift + step:+d} knots")
    first = {}  # the first step of each direction, from the unshifted plan
    if pool is not None and pool.sharing:
        first = dict(zip((1, -1), pool.solves(problem, [shifted_guess(problem, best, step) for step in (1, -1)],
                                              [None, None], [SHIFT_PENALTY] * 2, iterations, [callback(1), None])))
    for step in (1, -1):
        while True:
            if shift == 0 and step in first:
                candidate = first[step]
            else:
                candidate = solve_constrained(problem, shifted_guess(problem, best, step), penalty=SHIFT_PENALTY,
                                              max_iterations=iterations, callback=callback(step))
            solves += 1
            candidate_falls, infeasible, cost = rank(problem, candidate)
            if candidate_falls or infeasible or cost >= best.cost * (1.0 - IMPROVEMENT):
                break
            best, shift = candidate, shift + step
        if shift != 0:
            break
    return best, shift, solves


def pulse_seeds(problem: BalanceProblem) -> dict[str, Guess]:
    """A pulse guess for every joint and sign, named "pulse <joint><sign>"."""
    guesses = {}
    for joint, name in enumerate(problem.body.joint_names):
        for sign, label in ((1.0, "+"), (-1.0, "-")):
            guesses[f"pulse {name}{label}"] = pulse_guess(problem, joint, sign)
    return guesses


def warm_solve(
    problem: BalanceProblem, guess: Guess, start: Solution | None, iterations: int,
    callback: Callback | None = None,
) -> Solution:
    """The constrained solve from ``guess``, with the multipliers and penalty of ``start`` (a
    neighbour's or an earlier solve's solution) when it has them; ``callback(iteration, cost)``
    after each DDP iteration."""
    [solution] = warm_solves(problem, [guess], [start], iterations, [callback])
    return solution


def warm_solves(
    problem: BalanceProblem, guesses: list[Guess], starts: list[Solution | None], iterations: int,
    callbacks: list[Callback | None] | None = None, penalties: list[float | None] | None = None,
    pool: SolvePool | None = None,
) -> list[Solution]:
    """``warm_solve`` of every guess with its start and callback, solved together
    (``solve_constrained_batch``), or shared with the workers of ``pool``: each the same solution
    as alone; ``penalties[b]`` (None: the default) is the first penalty of a member whose start
    has no multipliers."""
    warm = [getattr(start, "multipliers", None) is not None for start in starts]
    multipliers = [start.multipliers if w else None for start, w in zip(starts, warm)]
    penalties = [start.penalty if w else penalty for start, w, penalty in zip(starts, warm, penalties or [None] * len(guesses))]
    callbacks = callbacks or [None] * len(guesses)
    if pool is not None and len(guesses) > 1:
        return pool.solves(problem, guesses, multipliers, penalties, iterations, callbacks)
    return solve_constrained_batch([problem] * len(guesses), guesses, multipliers, penalties,
                                   max_iterations=iterations, callbacks=callbacks)


@dataclass(frozen=True)
class Watch(Callback):
    """The live status line of a rung's solves and, named (``solving``), the solver's callback of
    one of them: its rung, its name, the iteration and cost, the time since ``started``."""

    status: Callable[[str], None]
    label: str
    started: float
    name: str = ""

    def solving(self, name: str) -> Watch:
        """The callback of the solve ``name``."""
        return replace(self, name=name)

    def __call__(self, iteration: int, cost: float) -> None:
        """The status line after an accepted DDP iteration."""
        self.status(f"{self.label}: {self.name}, iteration {iteration}, cost {cost:.4f}, "
                    f"{time.perf_counter() - self.started:.1f} s")


@dataclass(frozen=True)
class Report:
    """What a ladder reports, one object handed down to its solves (as Crocoddyl's callbacks):
    ``line(text)`` gets a permanent line as each rung starts and ends, ``status(text)`` the live
    status line at every DDP iteration (``Watch``); None: not reported."""

    line: Callable[[str], None] | None = None
    status: Callable[[str], None] | None = None

    def watch(self, label: str, started: float) -> Watch | None:
        """The live line of one rung's solves (None without ``status``)."""
        return None if self.status is None else Watch(self.status, label, started)


SILENT = Report()


def _watched(watch: Watch | None, name: str) -> Watch | None:
    return None if watch is None else watch.solving(name)


NEIGHBOUR_GUESSES = {"continuation": policy_guess, "neighbour states": states_guess}


def _screen(
    problem: BalanceProblem, guesses: dict[str, Guess], start: Solution | None, watch: Watch | None = None,
    stiff: bool = True, pool: SolvePool | None = None, memo: dict | None = None,
) -> tuple[dict[str, Solution], int]:
    """Every guess solved for ``screen_iterations``, together (``warm_solves``), the neighbour's
    from ``start``'s multipliers; and, if ``stiff``, the LQR plan's also from STIFF_PENALTY.
    Returns the screens and the number solved: a screen that does not depend on the neighbour is
    taken from ``memo`` (a rung's earlier attempt, ``best_of``) when it holds one, and put there."""
    members = {name: (guess, start if name in NEIGHBOUR_GUESSES else None, None) for name, guess in guesses.items()}
    if stiff and "lqr plan" in guesses:
        members["lqr plan, stiff"] = (guesses["lqr plan"], None, STIFF_PENALTY)
    memo = {} if memo is None else memo
    fresh = {name: member for name, member in members.items() if ("screen", name) not in memo}
    guess_list, starts, penalties = (list(column) for column in zip(*fresh.values())) if fresh else ([], [], [])
    solutions = warm_solves(problem, guess_list, starts, problem.settings.screen_iterations,
                            [_watched(watch, f"screening the {name} guess") for name in fresh], penalties, pool)
    memo.update({("screen", name): s for name, s in zip(fresh, solutions) if name not in NEIGHBOUR_GUESSES})
    solved = dict(zip(fresh, solutions))
    return {name: solved[name] if name in solved else memo[("screen", name)] for name in members}, len(fresh)


def rank(problem: BalanceProblem, solution: Solution) -> tuple[bool, bool, float]:
    """(falls, infeasible, cost); a non-finite trajectory (box-DDP returns one as a non-converged
    Solution with infinite cost) counts as falling, so it never outranks a finite one."""
    if not np.all(np.isfinite(solution.xs)):
        return True, True, float("inf")
    infeasible = violation(problem, solution.xs, solution.us) > FEASIBLE or solution.gap > 0.0
    return falls(problem.body, solution.xs), bool(infeasible), float(solution.cost)


def best_of(
    problem: BalanceProblem, previous: Solution | None, explore: bool, watch: Watch | None = None,
    pool: SolvePool | None = None, memo: dict | None = None,
) -> tuple[str, Solution, int]:
    """The best of the seeds (``_best_seed``). When the best stands but breaks the bounds, the
    neighbour's states are solved once more from each first penalty of NEIGHBOUR_STIFF_PENALTIES,
    without its multipliers, for twice a refine's iterations, and the best taken if it balances
    within the bounds (when every seed falls it is not tried: beyond a limit it only costs time).
    Near a strategy's limit the usual soft start (or the neighbour's multipliers) lets the first
    inner solve leave the bounds for a cheaper plan that violates them, and the later penalties
    cannot bring it back, while a stiff start stays near the feasible neighbour (four-link, half
    foot, +34.75 N s from the +34.70 N s plan: the soft start stalls 0.5 rad outside the bounds,
    the stiff ones reach the transcription's optimum; at +34.875 from +34.85, only the stiffer one
    does, in 611 iterations)."""
    name, best, solves = _best_seed(problem, previous, explore, watch, pool, memo)
    falling, infeasible, _ = rank(problem, best)
    if previous is None or falling or not infeasible:  # only a plan that stands outside the bounds
        return name, best, solves
    count = len(NEIGHBOUR_STIFF_PENALTIES)
    stiff = warm_solves(problem, [states_guess(previous)] * count, [None] * count,
                        2 * problem.settings.refine_iterations,
                        [_watched(watch, f"refining the neighbour states guess from the penalty {p:g}")
                         for p in NEIGHBOUR_STIFF_PENALTIES], list(NEIGHBOUR_STIFF_PENALTIES), pool)
    candidate = min(stiff, key=lambda solution: rank(problem, solution))
    if not any(rank(problem, candidate)[:2]):  # taken only when it balances within the bounds
        return "neighbour states, stiff", candidate, solves + count
    return name, best, solves + count


def _best_seed(
    problem: BalanceProblem, previous: Solution | None, explore: bool, watch: Watch | None,
    pool: SolvePool | None, memo: dict | None,
) -> tuple[str, Solution, int]:
    """Screen the neighbour's guesses and the LQR (and, if ``explore``, the pulses when all
    fall), refine each one that does not fall to convergence (the best one when all fall, a few
    iterations only) and keep the best. Returns the winning seed, its solution and the number of
    solves. ``watch`` observes every solve's iterations; ``pool`` shares the screens and refines.
    ``memo`` (a dict kept for one push) holds the screens and refines that do not depend on
    ``previous`` (the LQR's: the same problem, guess and start give the same solution), so that
    the push's next attempt, from another neighbour (``ladder_solutions``' halvings), reuses them."""
    memo = {} if memo is None else memo
    guesses = {"lqr": lqr_guess(problem), "lqr plan": lqr_plan_guess(problem)}
    if previous is not None:
        guesses.update({name: make(previous) for name, make in NEIGHBOUR_GUESSES.items()})
    screened, solves = _screen(problem, guesses, previous, watch, pool=pool, memo=memo)
    if explore and all(rank(problem, s)[0] for s in screened.values()):
        pulses, count = _screen(problem, pulse_seeds(problem), None, watch, pool=pool)
        screened.update(pulses)
        solves += count
    standing = {name: s for name, s in screened.items() if not rank(problem, s)[0]}
    if not standing:  # the caller halves the step instead; a last resort gets a few more iterations
        name = min(screened, key=lambda key: rank(problem, screened[key]))
        best = screened[name]
        if explore and not best.converged:
            best = warm_solve(problem, states_guess(best), best, problem.settings.falling_iterations,
                              _watched(watch, f"all fall: more iterations for the {name} guess"))
            solves += 1
        return name, best, solves
    refining = [name for name, candidate in standing.items()
                if not candidate.converged and ("refine", name) not in memo]
    refined = warm_solves(problem, [states_guess(standing[name]) for name in refining], [standing[name] for name in refining],
                          problem.settings.refine_iterations,
                          [_watched(watch, f"refining the {name} guess (it balances)") for name in refining],
                          pool=pool)
    memo.update({("refine", name): s for name, s in zip(refining, refined) if name not in NEIGHBOUR_GUESSES})
    standing.update({name: memo[("refine", name)] for name in standing if ("refine", name) in memo})
    standing.update(zip(refining, refined))
    solves += len(refining)
    name = min(standing, key=lambda key: rank(problem, standing[key]))
    return name, standing[name], solves


def beyond_limit(
    problem: BalanceProblem, previous: Solution, watch: Watch | None = None, pool: SolvePool | None = None,
) -> tuple[str, Solution, int]:
    """The cheap search of a rung beyond one without a plan (the module docstring)."""
    guesses = {name: make(previous) for name, make in NEIGHBOUR_GUESSES.items()}
    guesses["lqr plan"] = lqr_plan_guess(problem)
    screened, solves = _screen(problem, guesses, previous, watch, stiff=False, pool=pool)
    name = min(screened, key=lambda key: rank(problem, screened[key]))
    best = screened[name]
    if not best.converged:
        best = warm_solve(problem, states_guess(best), best, problem.settings.falling_iterations,
                          _watched(watch, f"refining the {name} guess"))
    return name, best, solves + 1


def ladder(push: float, step: float = DEFAULT.grid_step, start: float = 0.0) -> list[float]:
    """Pushes start + step, start + 2 step, ... below |push| (with its sign), then push itself."""
    sign, above = np.sign(push), abs(start)
    rungs = [float(sign * (above + step * i)) for i in range(1, int((abs(push) - above) / step + 1e-9) + 1)]
    if not rungs or abs(rungs[-1] - push) > 1e-9:
        rungs.append(float(push))
    return rungs


def _search_line(limit_passed: bool, again: bool, neighbour: bool) -> str:
    """The progress line of a rung's search: the cheap one beyond the limit, or the guesses screened
    (the neighbour's only on a push attempted ``again``, whose LQR screens ``best_of`` kept)."""
    if limit_passed:
        return "the cheap search beyond the last push without a plan"
    if again:
        return "screening the neighbour's two guesses (the LQR's screens kept from the last attempt)"
    return "screening the LQR, the LQR plan" + (" and the neighbour's two guesses" if neighbour else "")


def _verdict(rung: float, solution: Solution, seed: str, count: int, ranked: tuple, halve_to: float | None) -> str:
    """The progress line of a solved rung: falls or balances, the plan's cost, the winning guess."""
    solution_falls, infeasible, _ = ranked
    verdict = "falls" if solution_falls else "balances" + (" (bounds not met)" if infeasible else "")
    line = f"{rung:+.3f} N s: {verdict}, plan cost {solution.cost:.4f} from the {seed} guess, {count} solves"
    if halve_to is not None:
        line += f"; it balanced at the last rung, so halving the step to {halve_to:+.3f} N s"
    return line


def ladder_solutions(
    body: Body, rungs: list[float], settings: BalanceSettings = DEFAULT, report: Report = SILENT,
    pool: SolvePool | None = None, polished: set[float] | None = None, start: tuple[float, Solution] | None = None,
) -> Iterator[tuple[float, BalanceProblem, Solution, str, int]]:
    """Climb the ladder ``rungs`` (pushes of one sign, increasing in size) and yield every
    accepted rung as (push, problem, solution, seed, solves) -- the DDP solves of that rung,
    including those of a discarded falling attempt before a halving.

    When a rung falls after a balanced one, the step is halved (up to MAX_HALVINGS times) and
    the rungs in between are solved (and yielded) first, so the continuation can follow a
    strategy whose basin narrows. Once a rung of ``rungs`` has no plan, the later ones get the
    cheap search ``beyond_limit``. A balanced rung yields its plan polished by ``shift_polish``
    and passes the unpolished one on to the next rung (the module docstring); only the rungs in
    ``polished`` are polished when it is given (the others yield the plan found). The polish
    changes a plan's cost, never whether it falls or keeps the bounds, so the ladder's path, and
    the plans of the polished rungs, are the same either way. A push solved again after a halving
    reuses its screens and refines that do not depend on the neighbour (``best_of``'s memo: the
    same plans, fewer solves). ``report.line`` gets a line as each rung starts and ends;
    ``report.status`` a status line at every DDP iteration (rewritten in place by ``pinbal
    solve``); ``pool`` shares the rungs' screens and refines (``pinbal.control.solve_pool``: the same plans).
    ``start``: (push, plan) of a balanced push below the first rung, the first rung's neighbour."""
    (previous_push, previous), previous_falls, solves = start or (0.0, None), False, 0
    pending = list(rungs)
    halvings, limit_passed, grid, memos = 0, False, set(rungs), {}  # memos: best_of's, by push
    started, done = time.perf_counter(), 0
    while pending:
        rung = pending.pop(0)
        problem = BalanceProblem(body, rung, settings)
        can_halve = previous is not None and not (previous_falls or limit_passed) and halvings < MAX_HALVINGS
        label = f"{rung:+.3f} N s (rung {done + 1}/{done + len(pending) + 1}"
        if report.line is not None:
            report.line(f"{label}, {time.perf_counter() - started:.1f} s): "
                        f"{_search_line(limit_passed, rung in memos, previous is not None)}")
        watch = report.watch(label + ")", started)
        if limit_passed:
            seed, found, count = beyond_limit(problem, previous, watch, pool)
            solution = found
        else:
            seed, found, count = best_of(problem, previous, explore=not can_halve, watch=watch, pool=pool,
                                         memo=memos.setdefault(rung, {}))
            solution, shift, polish_solves = found, 0, 0
            if polished is None or rung in polished:
                solution, shift, polish_solves = shift_polish(problem, found, watch, pool)
            seed, count = seed + (f", shifted {shift:+d} knots" if shift else ""), count + polish_solves
        solves += count
        ranked = rank(problem, solution)  # a non-finite trajectory falls
        solution_falls, infeasible, _ = ranked
        halve_to = 0.5 * (previous_push + rung) if solution_falls and can_halve else None
        if report.line is not None:
            report.line(_verdict(rung, solution, seed, count, ranked, halve_to))
        if halve_to is not None:
            halvings += 1
            pending[:0] = [halve_to, rung]
            continue
        previous, previous_push, previous_falls, done = found, rung, solution_falls, done + 1
        limit_passed = limit_passed or ((solution_falls or infeasible) and rung in grid)
        yield rung, problem, solution, seed, solves
        solves = 0


def solve_push(
    body: Body, push: float, settings: BalanceSettings = DEFAULT, report: Report = SILENT, jobs: int = 1,
    start: tuple[float, Solution] | None = None,
) -> Optimum:
    """The cheapest balance found for ``push`` by the ladder of warm-started DDP solves
    (``ladder_solutions`` over ``ladder(push, settings.grid_step)``; the last rung is ``push``;
    ``report`` gets its lines and live status), on ``jobs`` processes (``pinbal.control.solve_pool``:
    the same plan as on one). Only the last rung's plan is polished (``shift_polish``): the rungs below
    it pass on their unpolished plans anyway, so the plan is the one of a ladder that polishes
    every rung (``pinbal.study.library``'s, whose every rung is a library trajectory). ``start``:
    (push, plan) of a balanced push of the same sign and settings, smaller: the ladder climbs from
    it instead of from zero (``pinbal.study.threshold``'s probes)."""
    rungs = ladder(push, settings.grid_step, 0.0 if start is None else start[0])
    with solve_pool(body, jobs) as pool:
        accepted = list(ladder_solutions(body, rungs, settings, report, pool, polished={rungs[-1]}, start=start))
    _rung, problem, solution, seed, _solves = accepted[-1]
    return Optimum(problem=problem, solution=solution, seed=seed, solves=sum(rung[4] for rung in accepted))
