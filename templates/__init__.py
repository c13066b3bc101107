"""Templates of the generated C, CMake and Makefile files (package data; see gen/base/resources.py)."""
