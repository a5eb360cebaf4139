"""Worlds: the World value, the BARN generator and its A* paths, the difficulty metrics, the real BARN and
DynaBARN importers and exporter, generator fidelity and the held-out test sets.

Depends on protocol only; knows nothing of the simulator, planners or results.
"""
