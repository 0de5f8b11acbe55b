"""``xembody audit``: the conventions of a dataset xembody did not write, inferred from its data.

:func:`audit` reads a TFDS/RLDS builder directory, a LeRobot v3 dataset or recordings, and returns
an :class:`AuditResult`: one :class:`Finding` per convention (answer, evidence, confidence; or
undetermined with the reason) and the :class:`~xembody.normalize.conventions.Conventions` they
make up. docs/audit.md says what is inferred, how, and what cannot be.

Importing this package is light (numpy); readers import h5py, pyarrow or TensorFlow when used.
"""

from __future__ import annotations

from xembody.interchange.audit.findings import Finding
from xembody.interchange.audit.report import AuditResult
from xembody.interchange.audit.run import audit

__all__ = ["AuditResult", "Finding", "audit"]
