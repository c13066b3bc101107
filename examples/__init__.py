"""The examples shipped with hybridgen (`hybridgen example` copies one out): package data."""
