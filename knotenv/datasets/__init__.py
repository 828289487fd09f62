"""Scripted knot demonstrations as Minari datasets (``python -m knotenv.datasets collect ...``).

See :mod:`knotenv.datasets.collect` for what a dataset holds, and :func:`demos_from_dataset` to clone one.
"""

from knotenv.datasets.collect import KNOT_CLASSES, collect_dataset, dataset_id, demos_from_dataset

__all__ = ["KNOT_CLASSES", "collect_dataset", "dataset_id", "demos_from_dataset"]
