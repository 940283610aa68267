"""Benchmarks: latency and side-by-side speed against the anchors (frenetix, commonroad-reactive-planner)."""
