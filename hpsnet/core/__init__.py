"""Layer 1, the base: errors, names, ports, units, the expression language, lookup tables, bounded
file reads, the output writer, the derivation cache and plugin discovery.  Imports nothing else of
hpsnet."""
