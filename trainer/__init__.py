"""Offline side: CommonRoad scenario adapter, assistive scenario generator, gymnasium environment, training."""

from mhhtof.trainer.bundled import bundled_scenarios  # noqa: E402  (cheap: importlib.resources only)

__all__ = ["bundled_scenarios"]
