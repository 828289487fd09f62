"""The learning benchmark: ``python -m knotenv.benchmark --suite symmetric --budget {smoke,full}``.

Rows (:mod:`.rows`), budgets (:mod:`.budgets`) and the table (:mod:`.table`); the command is :mod:`.__main__`.
"""
