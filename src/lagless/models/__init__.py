"""Environment models that the local side holds and renders."""

from lagless.models.plane import PlaneFeedback, parse_plane_update, plane_update

__all__ = ["PlaneFeedback", "parse_plane_update", "plane_update"]
