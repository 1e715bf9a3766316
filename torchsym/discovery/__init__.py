"""Symmetry discovery: candidate families, the paper's and the calibrated test, reports."""

from .api import discover
from .online import OnlineDiscovery, OnlineReport
from .streams import explore_online
from .report import Candidate, FamilyResult, InconclusiveWarning, SymmetryReport
from .soft import soft_confidence
from .survey import EnvSurvey, discover_envs

__all__ = ["discover", "OnlineDiscovery", "OnlineReport", "explore_online", "discover_envs", "EnvSurvey", "soft_confidence", "SymmetryReport", "Candidate", "FamilyResult", "InconclusiveWarning"]
