"""Test-wide setup.

The tests run pinbal's command line and meshcat server as child processes (``python -m
pinbal.cli``, ``python -c ...``). Started from the repository's root, such a child would put the
root on sys.path and import the source folder ``pinbal/`` instead of the installed package, in
which ``solvers/`` and ``viz/`` live as ``pinbal.solvers`` and ``pinbal.viz``. PYTHONSAFEPATH
(Python 3.11) keeps the working directory off the children's sys.path, so they test what is installed.
"""
import os

os.environ["PYTHONSAFEPATH"] = "1"
