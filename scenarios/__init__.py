"""Thesis scenarios: YAML configurations and drivers."""
