"""The version of hpsnet (one place: the package metadata reads it, see pyproject.toml)."""
__version__ = "0.1.0"
