"""xembody.results: experiment records and the docs' results tables rendered from them.

A record (:mod:`.record`) is one committed file, ``results/<name>.record.json``: a run's output
JSON, the exact command, the git revision, the machine and the date. ``docs/results.md`` and the
tables embedded in other pages are rendered from the records (:mod:`.render`, views by kind in
:mod:`.views`), and the numbers the docs cite are checked against them (:mod:`.citations`).
Command line: ``xembody results record`` and ``xembody results render [--check]``.
"""

from __future__ import annotations

from xembody.results.citations import NOT_RESULTS, Problem, check_citations, record_numbers
from xembody.results.record import (
    RECORD_SCHEMA,
    RECORD_SUFFIX,
    Record,
    machine_info,
    make_record,
    read_record,
    read_records,
    write_record,
)
from xembody.results.render import render_pages, stale_pages, write_pages
from xembody.results.views import KINDS, render_view

__all__ = [
    "KINDS",
    "NOT_RESULTS",
    "RECORD_SCHEMA",
    "RECORD_SUFFIX",
    "Problem",
    "Record",
    "check_citations",
    "machine_info",
    "make_record",
    "read_record",
    "read_records",
    "record_numbers",
    "render_pages",
    "render_view",
    "stale_pages",
    "write_pages",
    "write_record",
]
