"""Leaves every layer may use: output folders, package resources, the version."""
