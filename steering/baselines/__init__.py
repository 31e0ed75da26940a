"""Hand-written reference implementations of ``models/hps_typical.toml`` that ``hpsnet bench``
compares the generated code against (registered as ``BENCHMARKS`` by :mod:`hpsnet.steering.plugin`)."""
