"""Oracle progress: a diagnostic reward from the task's ground-truth progress (no VLM), for the oracle ladder."""

from methods.oracle.config import OracleConfig
from methods.oracle.method import ORACLE_VARIANTS, OracleProgress

__all__ = ["ORACLE_VARIANTS", "OracleConfig", "OracleProgress"]
