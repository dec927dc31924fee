"""Hyperparameter YAML files of :mod:`train.run` (a package only so that they ship as package data)."""
