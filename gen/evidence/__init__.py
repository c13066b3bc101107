"""The product's own evidence: the independent numpy reference, numeric verification, robustness
and firmware checks."""
