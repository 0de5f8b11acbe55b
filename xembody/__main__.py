"""``python -m xembody`` runs the command line."""

from xembody.cli import main

raise SystemExit(main())
