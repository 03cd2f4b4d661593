"""Bundled data: the paper's two rigs."""
