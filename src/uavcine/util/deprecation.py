"""Renamed names: the old one keeps working for one release and says so.

A public name that changes (a keyword, an attribute) keeps its old spelling as an alias for
one minor release: using it warns with a :class:`DeprecationWarning` that names the new one,
then the alias goes. Python shows a ``DeprecationWarning`` raised from ``__main__`` and under
pytest by default, hides it elsewhere (``python -W default`` shows them all).
"""

from __future__ import annotations

import warnings

__all__ = ["REMOVED_IN", "warn_renamed"]

#: The release that drops the aliases of the names renamed in 0.2.
REMOVED_IN = "0.3"


def warn_renamed(old: str, new: str) -> None:
    """Warn that ``old`` is now ``new`` (a :class:`DeprecationWarning` at the caller's caller).

    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     warn_renamed("f(estimator=...)", "f(q_estimator=...)")
    >>> print(w[0].message)
    f(estimator=...) is deprecated: use f(q_estimator=...) (the alias goes in uavcine 0.3)
    """
    warnings.warn(
        f"{old} is deprecated: use {new} (the alias goes in uavcine {REMOVED_IN})",
        DeprecationWarning,
        stacklevel=3,
    )
