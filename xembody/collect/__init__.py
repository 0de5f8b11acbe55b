"""xembody.collect (see DESIGN.md)."""

__all__: list[str] = []
