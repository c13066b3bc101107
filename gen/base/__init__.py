"""Leaves every layer may use: output folders, signals, package resources, the version."""
