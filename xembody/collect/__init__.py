"""xembody.collect (see docs/conventions.md)."""

__all__: list[str] = []
