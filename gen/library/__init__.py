"""Using a generated library from Python: the ctypes loader, driven by the manifest."""
