"""The balance problem and its controllers: the criterion, the optimal control problem, the LQR,
the closed-loop simulation and its strategy, the push ladder (its rungs' solves shared with
forked workers by ``solve_pool``).
"""
