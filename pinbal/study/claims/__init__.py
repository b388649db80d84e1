"""The claims report: every claim C1-C21 of CLAIMS.md (in this package), what the paper says, what
pinbal measured.

One function a claim (``one_link``, ``two_link``, ``four_link``, ``general``; the LQR threshold
claims from a table in ``lqr_claims``), registered with the body, feet and rows it reads
(``registry``); the thresholds are defined in ``sweep``. The notes are written from the numbers; no
threshold is tuned to match the paper.
"""
from __future__ import annotations

from importlib import resources

from pinbal.study.claims import four_link, general, lqr_claims, one_link, two_link  # noqa: F401  (they register)
from pinbal.study.claims.registry import REGISTRY
from pinbal.study.claims.registry import evaluate_all as evaluate
from pinbal.study.claims.report import headline, write_claims
from pinbal.study.claims.tables import results_from_tables

__all__ = ["REGISTRY", "claims_text", "evaluate", "headline", "results_from_tables", "write_claims"]


def claims_text() -> str:
    """CLAIMS.md, the paper's claims numbered."""
    return resources.files("pinbal.study.claims").joinpath("CLAIMS.md").read_text()
