"""``plant.layout``: the mjData and mjContact layouts the compiled tick reads contacts
with, laid out from ``mujoco.introspect``, against the binding's own arrays on a live
step in contact; a wrong layout is refused, not read."""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np
import pytest

from mj_teleop.plant import layout

_BALLS = """<mujoco><worldbody><geom type="plane" size="1 1 .1"/>
<body pos="0 0 .09"><freejoint/><geom size=".1"/></body>
<body pos=".3 0 .09"><freejoint/><geom type="box" size=".1 .1 .1"/></body>
</worldbody></mujoco>"""


def _in_contact() -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjModel.from_xml_string(_BALLS)
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d)
    assert d.ncon >= 2 and d.nefc > 0
    return m, d


def test_the_table_reads_what_the_binding_shows():
    m, d = _in_contact()
    row = layout.contact_table(m, d)
    base = int(row[0])
    assert base == d._address
    ncon = ctypes.c_int.from_address(base + int(row[1])).value
    nefc = ctypes.c_int.from_address(base + int(row[2])).value
    assert (ncon, nefc) == (d.ncon, d.nefc)
    at = ctypes.c_void_p.from_address(base + int(row[3])).value
    size = int(row[6])
    for c in range(d.ncon):
        here = at + c * size
        geom = np.ctypeslib.as_array((ctypes.c_int * 2).from_address(here + int(row[7])))
        np.testing.assert_array_equal(geom, d.contact.geom[c])
        assert ctypes.c_int.from_address(here + int(row[8])).value == d.contact.efc_address[c]
        assert ctypes.c_int.from_address(here + int(row[9])).value == d.contact.dim[c]
        frame = np.ctypeslib.as_array((ctypes.c_double * 9).from_address(here + int(row[10])))
        np.testing.assert_array_equal(frame, d.contact.frame[c])
    for i, name in ((4, "efc_J"), (5, "efc_force")):
        assert ctypes.c_void_p.from_address(base + int(row[i])).value == getattr(
            d, name).ctypes.data
    assert row[11] == m.nv


def test_a_wrong_layout_is_refused(monkeypatch):
    m, d = _in_contact()
    # mjtBool laid out as an int: every offset after mjData's first bool moves
    monkeypatch.setitem(layout._SCALARS, "mjtBool", ctypes.c_int)
    layout.struct.cache_clear()
    try:
        with pytest.raises(layout.LayoutError, match="mjData"):
            layout.contact_table(m, d)
    finally:
        monkeypatch.undo()
        layout.struct.cache_clear()
    layout.contact_table(m, d)


@pytest.mark.parametrize("after, stepped", [
    (None, True),     # every field shifted: seen on this step's contacts
    ("pos", False),   # the fields after pos shifted: seen with no contact at all
])
def test_a_wrong_contact_layout_is_refused(monkeypatch, after, stepped):
    m, d = _in_contact()
    if not stepped:
        d = mujoco.MjData(m)
    real = layout.struct

    def wrong(name):
        s = real(name)
        if name != "mjContact":
            return s
        fields = list(s._fields_)
        at = 0 if after is None else [f for f, _ in fields].index(after) + 1
        fields.insert(at, ("pad", ctypes.c_double))
        return type(name, (ctypes.Structure,), {"_fields_": fields})

    monkeypatch.setattr(layout, "struct", wrong)
    with pytest.raises(layout.LayoutError, match="mjContact"):
        layout.contact_table(m, d)
