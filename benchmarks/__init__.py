"""Hand-written reference implementations used by ``hpsnet bench`` as baselines."""
