"""Every dynamic claim holds on nudged runs (``tests/verdicts.py``): nominal, the wall's
stiffness x (1 ± 1e-9) and the operator's command x (1 + 1e-9), on this build.

CI runs this module on the newest and on the oldest supported build, so no claim holds
on one and not the other.  The claims' own tests (and the README) quote them; a claim
that fails here is on a knife-edge: choose its case so it holds with room, or correct it.
"""

from __future__ import annotations

import pytest
from verdicts import CLAIMS, NUDGES, evaluate, holds

pytestmark = [pytest.mark.slow, pytest.mark.verdict]


@pytest.mark.parametrize("nudge", NUDGES)
@pytest.mark.parametrize("claim", CLAIMS, ids=[c.name for c in CLAIMS])
def test_the_claim_holds_on_a_nudged_run(claim, nudge):
    values = evaluate(claim, nudge)
    failed = [f"{name} = {values[name]!r}, needs {op} {threshold}"
              for name, op, threshold in claim.checks if not holds(op, values[name], threshold)]
    assert not failed, f"{claim.name} ({claim.where}), {nudge}: " + "; ".join(failed)
