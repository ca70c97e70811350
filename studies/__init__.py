"""Hydra-configured studies that reproduce the papers' experiments (``python -m studies``)."""
