"""Figures and animations; nothing here is imported by the physics."""
