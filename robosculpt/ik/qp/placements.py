"""Pinocchio's joint placements read in place, for the kernels of :mod:`robosculpt.ik.qp.kernels`.

``data.oMi`` is a C++ vector of SE3 placements; Pinocchio's Python accessor builds one proxy object per
element and access (some 5 us each on the bench machine). Each SE3 stores its 3x3 rotation column-major and
then its translation (12 doubles, 96 bytes, no padding in Pinocchio 3 and 4), and the vector is contiguous,
so one NumPy array over that memory, (njoints, 12), reads every placement with no call. :class:`JointPlacements`
builds that view once and checks it against the accessor; where the layout differs (another build), it
copies the placements through the accessor each step instead (slower, the same numbers).
"""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

__all__ = ["JointPlacements"]


class JointPlacements:
    """(njoints, 12) placements of ``data.oMi``: column-major rotation, then translation (m).

    Args:
        model: The Pinocchio model.
        data: Its data; the view stays valid as long as ``data`` lives (this object keeps a reference).
    """

    def __init__(self, model: Any, data: Any) -> None:
        import pinocchio as pin

        self.data = data
        self.njoints = int(model.njoints)
        v = 0.1 * np.arange(1, model.nv + 1)  # a configuration with no zero angle: no coincidental match
        pin.forwardKinematics(model, data, pin.integrate(model, pin.neutral(model), v))
        self.view: np.ndarray | None = self._raw()
        self.array = self.view if self.view is not None else np.zeros((self.njoints, 12))

    def _raw(self) -> np.ndarray | None:
        oMi = self.data.oMi
        base = int(oMi[0].rotation.__array_interface__["data"][0])
        buf = (ctypes.c_double * (12 * self.njoints)).from_address(base)
        view = np.ctypeslib.as_array(buf).reshape(self.njoints, 12)
        self._buffer = buf  # the ctypes buffer the view is made of
        for j in range(self.njoints):
            M = oMi[j]
            if not (np.array_equal(view[j, :9], M.rotation.ravel(order="F")) and np.array_equal(view[j, 9:], M.translation)):
                return None
        return view

    def refresh(self) -> np.ndarray:
        """The placements after Pinocchio's last kinematics pass (a copy only where the view failed)."""
        if self.view is None:
            oMi = self.data.oMi
            for j in range(self.njoints):
                M = oMi[j]
                self.array[j, :9] = M.rotation.ravel(order="F")
                self.array[j, 9:] = M.translation
        return self.array
