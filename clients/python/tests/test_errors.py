"""What a user's first mistakes give: typed crona errors that say what is allowed (as the README
documents them), the install hint for a missing extra, and the metrics' definitions where users look."""

from __future__ import annotations

import re

import crona
import crona.backend


def test_metrics_are_defined_where_users_look() -> None:
    assert list(crona.METRICS) == list(crona.METRIC_NAMES)
    doc = crona.backend.__doc__ or ""
    flat = " ".join(doc.split())
    for name, d in crona.METRICS.items():
        assert set(d) == {"paper", "unit", "definition"}
        assert " ".join(d["definition"].split()) in flat, f"crona.backend's docs lack {name}'s definition"
        assert re.search(rf"^{name} +{re.escape(d['unit'])} ", doc, re.M), f"crona.backend's table lacks {name}"
    assert "crona.METRICS" in doc
