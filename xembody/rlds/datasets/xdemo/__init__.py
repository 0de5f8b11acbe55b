"""The ``xdemo`` dataset folder (see :mod:`xembody.rlds.datasets`)."""

__all__: list[str] = []
