"""Policies that drive the knot envs: scripted baselines and loaders for learned models."""
