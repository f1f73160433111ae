"""The project's validation studies, outside the installed package (see benchmarks/README.md).

Each module is one study, run from the repository's root as ``python -m benchmarks.NAME``
(``--quick`` for its smallest setting); each writes one page, ``reports/<what it measures>.md``,
with its numbers beside it (``.json``, and ``.png`` when it draws one). The studies import
washfit; washfit never imports them.
"""
