"""Layer 2, models: the component base and library lookup, model files, validation, the
:class:`~hpsnet.model.model.Model` and its variants.  Imports only :mod:`hpsnet.core`."""
