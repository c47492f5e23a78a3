"""Shipped scenarios: the paper's case first."""

from hybridctl.scenarios.base import Claim, Scenario
from hybridctl.scenarios.paper import PAPER_CONTROLLERS, paper_claims, paper_scenario

__all__ = ["PAPER_CONTROLLERS", "Claim", "Scenario", "paper_claims", "paper_scenario"]
