"""TFDS dataset folders for ``tfds build`` (TFDS's own layout: ``<name>/<name>_dataset_builder.py``).

``tfds build <this dir>/xdemo`` puts this directory on ``sys.path`` and imports
``xdemo.xdemo_dataset_builder``; nothing else lives here, so no installed top-level package (such
as the ``rlds`` library) is shadowed in that process.
"""

__all__: list[str] = []
