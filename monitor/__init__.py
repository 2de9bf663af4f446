"""Condition monitoring from a motor's stator current (and line voltage): windows, quality gate, features."""
