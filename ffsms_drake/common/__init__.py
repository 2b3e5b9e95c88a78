"""Helpers every layer may use: the checked YAML loader, argument checks, atomic result writes."""
