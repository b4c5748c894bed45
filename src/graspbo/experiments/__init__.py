"""The paper's Section III regenerated: ground truth, 1-D scans, Table I, BO vs random, peers.

``graspbo experiment <name>`` runs one (``all``: every one) and regenerates
``docs/results.md`` from the outputs in ``results/``. One module per experiment; the
measures they share are in :mod:`graspbo.experiments.incumbent`.
"""

from graspbo.experiments.cli import register

__all__ = ["register"]
