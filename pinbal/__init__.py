"""pinbal: optimal-control balance of jointed bodies (Atkeson & Stephens 2007).

The public API, imported on first use (``import pinbal`` stays fast)::

    import pinbal

    body = pinbal.load_body("two_link")                  # or a path to your own URDF
    run = pinbal.run_push(body, 17.5, "ddp")             # optimize, simulate, summarise
    print(run.summary.strategy, run.summary.falls)       # hip False
    pinbal.save_html(run, "two_link.html")               # its replay, a page that plays offline

- ``load_body``: a built-in body or a URDF path (``pinbal.model.body``);
- ``BalanceSettings``: step, horizon, weights, grid, budgets (``pinbal.settings``);
- ``BalanceProblem``: the optimal control problem of one push (``pinbal.control.problem``);
- ``solve_push``: its cheapest balance by continuation (``pinbal.control.optimize``);
- ``Report``: what a solve reports as it goes, its rungs' lines and the live status, for
  ``solve_push`` and ``run_push`` (``report=pinbal.Report(line=print)``);
- ``run_push``: solve (or not, ``"lqr"``), simulate the closed loop, summarise (``pinbal.study.one_push``);
- ``Sensing``: the closed loop's delay, measurement noise and prediction, for ``run_push``
  (``pinbal.control.sensing``);
- ``PushShape``: a push's duration, force profile, site and angle, for
  ``BalanceSettings(push_shape=...)`` (``pinbal.push_shape``);
- ``save_html`` and ``show``: a run's replay page, written to a file that plays offline or served
  on 127.0.0.1 (``pinbal.viz.display``);
- ``lqr`` and ``simulate``: the modules of the LQR baseline (``lqr.upright_lqr``) and of the
  closed-loop simulation (``simulate.simulate``, ``simulate.falls``);
- ``__version__``: the installed distribution's version.
"""
from __future__ import annotations

import importlib

_API = {  # name: the module that defines it
    "load_body": "pinbal.model.body",
    "BalanceSettings": "pinbal.settings",
    "BalanceProblem": "pinbal.control.problem",
    "solve_push": "pinbal.control.optimize",
    "Report": "pinbal.control.optimize",
    "run_push": "pinbal.study.one_push",
    "Sensing": "pinbal.control.sensing",
    "PushShape": "pinbal.push_shape",
    "save_html": "pinbal.viz.display",
    "show": "pinbal.viz.display",
}
_MODULES = {"lqr": "pinbal.control.lqr", "simulate": "pinbal.control.simulate"}
__all__ = [*_API, *_MODULES, "__version__"]


def __getattr__(name: str):
    """The API's names, each imported when first asked for."""
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
    elif name in _MODULES:
        value = importlib.import_module(_MODULES[name])
    elif name == "__version__":
        from importlib.metadata import version

        value = version("pinbal")
    else:
        raise AttributeError(f"module 'pinbal' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
