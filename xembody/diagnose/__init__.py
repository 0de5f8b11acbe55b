"""xembody.diagnose (see DESIGN.md)."""

__all__: list[str] = []
