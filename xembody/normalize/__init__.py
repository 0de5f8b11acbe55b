"""xembody.normalize (see DESIGN.md)."""

__all__: list[str] = []
