"""Replication of Zuo's MADDPG deception experiments in a multi-agent particle world."""

__version__ = "1.0.0"
