"""The arm: reading and validating arm files (with their expressions) and URDFs."""
