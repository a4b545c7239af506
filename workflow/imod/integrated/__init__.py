"""Integrated model: per-arm structure + optics + correction loops, fringe tracking across arms (issue 6)."""
