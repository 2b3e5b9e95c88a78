"""Closed-loop diagram builders."""
