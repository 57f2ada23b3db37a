"""Reading a rerun recording back in the tests: every entity's components, by time."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from mj_teleop.recording import TIMELINE


class Recording:
    """The recording store of an .rrd: entity -> component -> [(times ns | None, column)]."""

    def __init__(self, path: Path):
        from rerun.chunk import RrdReader

        self.data: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
        for chunk in RrdReader(path).stream().to_chunks():
            rb = chunk.to_record_batch()
            names = rb.schema.names
            times = (rb.column(TIMELINE).to_numpy().astype("timedelta64[ns]").astype(np.int64)
                     if TIMELINE in names else None)
            for name in names:
                if name not in ("rerun.controls.RowId", TIMELINE):
                    self.data[chunk.entity_path][name].append((times, rb.column(name)))

    def entities(self) -> set[str]:
        return set(self.data)

    def rows(self, entity: str, component: str) -> tuple[np.ndarray | None, list]:
        """Every row of a component, in time order: (times ns or None if static, values)."""
        parts = self.data["/" + entity][component]
        assert parts, (entity, component)
        if parts[0][0] is None:
            assert len(parts) == 1 and len(parts[0][1]) == 1, (entity, component)
            return None, parts[0][1].to_pylist()
        times = np.concatenate([p[0] for p in parts])
        values = [v for p in parts for v in p[1].to_pylist()]
        order = np.argsort(times, kind="stable")
        return times[order], [values[i] for i in order]

    def series(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        times, values = self.rows(entity, "Scalars:scalars")
        assert all(len(v) == 1 for v in values)
        return times, np.array([v[0] for v in values], dtype=np.float64)

    def exact(self) -> dict:
        """Everything but the row ids (rerun's own), for comparing two files exactly."""
        return {(e, c): [(None if t is None else t.tolist(), v.to_pylist()) for t, v in parts]
                for e, comps in self.data.items() for c, parts in comps.items()}
