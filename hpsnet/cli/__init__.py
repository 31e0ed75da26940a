"""Layer 6, the command line (``hpsnet ...``): a thin front end over the layers below."""
