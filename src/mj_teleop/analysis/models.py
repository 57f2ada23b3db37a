"""Every linear model by name, collected from the architectures (section 4).

Each architecture declares its linear models beside its time-domain law
(``ControllerSpec.linear_models`` in ``controllers/<kind>.py``; the rows
format is ``controllers.linear``), so the hybrid-matrix solver
(``twoport.hybrid_matrix``) needs no edit for a new one: ``LINEAR_MODELS``
is a live view of the built-in, entry-point and ``register``'d architectures'
models: the one registry of linear models is ``ControllerSpec.linear_models``
(register a model by registering an architecture that has it).

Pure numpy.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from mj_teleop.controllers import specs
from mj_teleop.controllers.linear import Rows, RowsFunction, common_terms, empty_rows
from mj_teleop.controllers.pd import rows_pd
from mj_teleop.controllers.smc import check_theta, rows_smc, rows_smc_boundary
from mj_teleop.errors import SceneError

__all__ = ["LINEAR_MODELS", "Rows", "RowsFunction", "check_theta", "common_terms",
           "empty_rows", "linear_model", "rows_pd", "rows_smc", "rows_smc_boundary"]


class _LinearModels(Mapping):
    """Model name -> rows function, over every architecture now registered."""

    def _all(self) -> dict[str, RowsFunction]:
        out: dict[str, RowsFunction] = {}
        for spec in specs().values():
            out.update(spec.linear_models)
        return out

    def __getitem__(self, name: str) -> RowsFunction:
        return self._all()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())


#: Model name -> its rows function; the solver looks models up here.
LINEAR_MODELS: Mapping[str, RowsFunction] = _LinearModels()


def linear_model(name: str) -> RowsFunction:
    """The rows function of a model.

    Raises:
      SceneError: an unknown name, listing the registered ones.
    """
    try:
        return LINEAR_MODELS[name]
    except (KeyError, TypeError):
        raise SceneError(f"model = {name!r}: no linear model of that name; registered models: "
                         f"{', '.join(LINEAR_MODELS)}") from None
