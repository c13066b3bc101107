"""The bundled arm files (package data; see gen/base/resources.py)."""
