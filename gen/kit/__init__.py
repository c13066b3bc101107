"""Emitting and building a kit: the shared contract, the templates' rendering, the compiler, the
footprint, and codegen, which runs the pipeline."""
