"""The hpsnet component library.

Each module is a small set of components, each a declaration of ports,
parameters (with units) and equations -- like a Modelica Standard Library file.
Model files refer to them as ``module.Class`` (``rotational.Inertia``).
"""
