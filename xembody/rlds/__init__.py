"""xembody.rlds (see DESIGN.md)."""

__all__: list[str] = []
