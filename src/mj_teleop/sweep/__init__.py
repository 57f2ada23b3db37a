"""Parameter sweeps: many runs of one scene on any ``concurrent.futures.Executor``.

A sweep is a base scene and a list of *axes*.  Each axis is one or more scene
keys (anything ``--set`` accepts) and the values they take together; the
points are the cartesian product of the axes, in grid order (the last axis
varies fastest).  Every point is the base scene with its overrides applied
and validated up front (``Scene.with_overrides``), so a bad key, a bad value
or a delay that is not a whole number of ticks is refused before anything
runs or is written.

Each point runs ``simulate.run`` and ``metrics.compute`` in a worker and
returns a row: the point's values, every metric, ``status`` (``ok``,
``diverged``, ``error``), the error message, the divergence time, the run's
wall time and the scene's content hash (sha256 of ``scene.to_toml``).  A
run's result depends on its scene only (the seed is ``sim.seed``), so a row
is the same whatever the executor and the number of workers.

The executor is anything with ``submit(fn, *args) -> Future``: a local
``ProcessPoolExecutor``, the in-process ``InProcessExecutor``, Dask's
``Client.get_executor(pure=False)``, or a user's own.  pandas, pyarrow,
xarray and distributed are optional (``pip install 'mj-teleop[sweep]'``);
without them a sweep still runs and writes ``sweep.csv``.

Outputs (``write_tables``): ``sweep.csv`` (rewritten atomically as rows
complete, at most once a second, and at the end), ``sweep.parquet`` (at the
end, with pandas and pyarrow), ``sweep.toml`` (the base scene and the axes:
``mj-teleop sweep DIR/sweep.toml`` re-runs the sweep from it alone) and, with
``keep_runs``, ``runs/<hash>/`` per point (``write_point_run``).

One concept a module (numpy at import; pandas, pyarrow, xarray, distributed
and matplotlib are imported when a table, an executor or a plot needs them):

``grid``
    ``Axis``, the SPEC strings (``parse_spec``), the API's grid
    (``axes_from_grid``) and its validated points (``Point``, ``expand``).
``point``
    one point: its run in a worker (``run_point``), its row and its run folder.
``executors``
    ``InProcessExecutor`` and the executors of ``--jobs`` / ``--executor``
    (``open_executor``).
``table``
    the rows as ``sweep.csv`` (and read back for ``--resume``), a DataFrame,
    an xarray Dataset, and the folder's tables (``write_tables``).
``folder``
    ``sweep.toml`` written and read back, and ``--resume``'s checks of a
    folder (``check_sweep_folder``).
``result``
    ``SweepResult``; its plot is drawn by ``plot`` (``sweep_plot``).
``run``
    ``sweep``: the points submitted, their rows kept as they finish.

``mj_teleop.sweep`` as an attribute of the package ``mj_teleop`` is the
function ``sweep`` (``mj_teleop/__init__`` imports it over this package's
name), and so is ``import mj_teleop.sweep as m``, which reads that attribute.
This package is ``importlib.import_module("mj_teleop.sweep")``; its parts
are imported by name (``from mj_teleop.sweep.grid import Axis``), never
``import mj_teleop.sweep.grid as g``, which goes through the function and
fails.  No argparse here: the command, and its ``--grid`` / ``--zip`` flags,
is ``cli/sweep.py``.
"""

from mj_teleop.sweep.executors import (
    InProcessExecutor,
    check_executor_address,
    open_executor,
)
from mj_teleop.sweep.executors import (
    _require_distributed as _require_distributed,  # the command checks it before a cluster
)
from mj_teleop.sweep.folder import check_sweep_folder, is_sweep_file, load_sweep_toml, sweep_toml
from mj_teleop.sweep.grid import (
    MAX_POINTS,
    SPEC_DIGITS,
    Axis,
    Point,
    axes_from_grid,
    check_axes,
    expand,
    parse_spec,
    scene_hash,
)
from mj_teleop.sweep.plot import sweep_plot
from mj_teleop.sweep.point import (
    INFO_COLUMNS,
    STATUSES,
    metric_names,
    point_row,
    run_point,
    write_point_run,
)
from mj_teleop.sweep.result import SweepResult
from mj_teleop.sweep.run import sweep
from mj_teleop.sweep.table import (
    EXTRA,
    csv_text,
    dataframe,
    dataset,
    has_parquet,
    read_finished,
    write_tables,
)

__all__ = [
    "EXTRA",
    "INFO_COLUMNS",
    "MAX_POINTS",
    "SPEC_DIGITS",
    "STATUSES",
    "Axis",
    "InProcessExecutor",
    "Point",
    "SweepResult",
    "axes_from_grid",
    "check_axes",
    "check_executor_address",
    "check_sweep_folder",
    "csv_text",
    "dataframe",
    "dataset",
    "expand",
    "has_parquet",
    "is_sweep_file",
    "load_sweep_toml",
    "metric_names",
    "open_executor",
    "parse_spec",
    "point_row",
    "read_finished",
    "run_point",
    "scene_hash",
    "sweep",
    "sweep_plot",
    "sweep_toml",
    "write_point_run",
    "write_tables",
]
