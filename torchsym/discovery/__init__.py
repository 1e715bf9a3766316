"""Symmetry discovery: candidate families, the paper's and the calibrated test, reports."""

from .api import discover
from .online import OnlineDiscovery, OnlineReport
from .streams import explore_online
from .report import Candidate, FamilyResult, InconclusiveWarning, SymmetryReport
from .soft import soft_confidence

__all__ = ["discover", "OnlineDiscovery", "OnlineReport", "explore_online", "soft_confidence", "SymmetryReport", "Candidate", "FamilyResult", "InconclusiveWarning"]
