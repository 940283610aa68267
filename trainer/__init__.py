"""Offline side: CommonRoad scenario adapter, assistive scenario generator, gymnasium environment, training."""
