"""Layer 3, assembly: flattening the components' equations, the mechanical matrices, operating
points, the frequency-domain network, code generation and the compiled systems.  Imports
:mod:`hpsnet.core` and :mod:`hpsnet.model`."""
