"""The documentation, installed with the package as data (`hybridgen docs` lists it; see
gen/base/resources.py)."""
