"""Numerics no model knows: the RODAS4 integrator and LAPACK access."""
