"""The bundled arm files (package data; see gen/resources.py)."""
