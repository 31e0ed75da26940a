"""Errors that carry where a problem is: file, component, port or parameter.

Every user-facing failure in hpsnet is a :class:`ModelError` (or a subclass).
The CLI prints ``str(error)`` and exits with code 2; it never shows a traceback
for these.
"""
from __future__ import annotations


class ModelError(ValueError):
    """A problem in a model file or in the user's request.

    ``where`` names the thing at fault (``"component 'wheel'"``,
    ``"port 'rack.flange'"``, ``"parameter 'torsion_bar.k'"``); ``file`` the
    model file.  The message reads ``FILE: WHERE: what is wrong``.
    """

    def __init__(self, message: str, *, file: str | None = None, where: str | None = None):
        self.file = file
        self.where = where
        self.message = message
        super().__init__(self._text())

    def _text(self) -> str:
        parts = [p for p in (self.file, self.where) if p]
        return ": ".join(parts + [self.message])

    def located(self, file: str | None = None, where: str | None = None) -> "ModelError":
        """Return the same error with file/where filled in if they were missing."""
        self.file = self.file or file
        self.where = self.where or where
        self.args = (self._text(),)
        return self


class AnalysisError(ModelError):
    """An analysis cannot give a trustworthy answer (and says why)."""
