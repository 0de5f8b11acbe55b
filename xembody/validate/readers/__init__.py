"""Readers: one adapter per source, each delivering a :class:`~xembody.validate.episodes.LoadedDataset`.

- :class:`~xembody.validate.readers.tfds.TfdsReader`: a built ``xdemo/<config>`` (TFDS).
- :class:`~xembody.validate.readers.lerobot.LeRobotReader`: a ``xembody export lerobot`` directory.
- :class:`~xembody.validate.readers.raw.RawReader`: the HDF5 recordings of ``xembody collect``.
"""
