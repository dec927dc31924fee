"""Hyperparameter YAML files of :mod:`dhc_bench.train.run` (a package only so that they ship as package data)."""
