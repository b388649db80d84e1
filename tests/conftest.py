"""Test-wide setup.

The tests run pinbal's command line and meshcat server as child processes (``python -m
pinbal.cli``, ``python -c ...``). Started from the repository's root, such a child would put the
root on sys.path and import the source folder ``pinbal/`` instead of the installed package, in
which ``solvers/`` and ``viz/`` live as ``pinbal.solvers`` and ``pinbal.viz``. PYTHONSAFEPATH
(Python 3.11) keeps the working directory off the children's sys.path, so they test what is installed.

``ray_engine``: a RayEngine on a Ray of 2 CPUs the test module starts (tests/test_engine.py and
tests/test_reproduce_progress.py).
"""
import os
from pathlib import Path

import pytest

os.environ["PYTHONSAFEPATH"] = "1"


@pytest.fixture(scope="module")
def ray_engine():
    ray = pytest.importorskip("ray")
    from pinbal import engine as engine_module
    from pinbal.engine import RayEngine, _in_folder

    # started as the engine starts its own: from the folder holding the pinbal under test (Ray puts
    # the driver's working folder first on its workers' sys.path, and CI runs from the checkout,
    # whose source folders are not the installed package)
    with _in_folder(Path(engine_module.__file__).resolve().parent.parent):
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False,
                 _system_config={"worker_niceness": 0})
    try:
        engine = RayEngine()
        assert not engine.owned  # the test's Ray, left running by the engine
        yield engine
    finally:
        ray.shutdown()
