"""Symmetry discovery: candidate families, the paper's and the calibrated test, reports."""

from .api import discover
from .report import Candidate, FamilyResult, InconclusiveWarning, SymmetryReport
from .soft import soft_confidence

__all__ = ["discover", "soft_confidence", "SymmetryReport", "Candidate", "FamilyResult", "InconclusiveWarning"]
