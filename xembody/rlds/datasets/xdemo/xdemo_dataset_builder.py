"""``xdemo`` for TFDS's command line: ``tfds build``.

::

    XEMBODY_IMAGE_SIZE=64 tfds build xembody/rlds/datasets/xdemo --config panda \\
        --data_dir ~/tensorflow_datasets --manual_dir data/raw

TFDS names this module ``xdemo.xdemo_dataset_builder`` and the dataset ``xdemo`` (the module
name less ``_dataset_builder``). ``Builder`` is :class:`xembody.rlds.xdemo.Xdemo` itself
(configs, features, generation, side files); it is not registered a second time. The raw
recordings come from ``--manual_dir`` (or ``$XEMBODY_RAW_DIR``); the image size from
``$XEMBODY_IMAGE_SIZE`` (TFDS asks for the features before it tells the builder the manual dir;
default 128). Pass ``--config <name>``: a config without recordings under the manual dir fails.
With ``--beam_pipeline_options=runner=DirectRunner,direct_num_workers=2,...`` the examples are
made in that Beam pipeline (as ``xembody build --beam``). Unlike ``xembody build``, ``tfds build``
writes with TFDS's own rules (no version swap; ``--overwrite`` deletes the old version first).
"""

from __future__ import annotations

from xembody.rlds.xdemo import Xdemo


class Builder(Xdemo, skip_registration=True):  # type: ignore[call-arg]
    """The ``xdemo`` builder as loaded by ``tfds build`` (see the module docstring)."""


__all__ = ["Builder"]
