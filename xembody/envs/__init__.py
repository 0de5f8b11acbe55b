"""xembody.envs (see DESIGN.md)."""

__all__: list[str] = []
