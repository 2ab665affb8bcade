"""airframe_frame (the loop's one compiled airframe call per frame) is the three kernels it replaces."""

import numpy as np

from sim.airframe import airframe_params
from sim.config.aircraft import load_aircraft
from sim.core import state as S
from sim.core.airframe import (
    N_DIAG,
    N_HUB_MOTION,
    airframe_derivs,
    airframe_frame,
    airframe_step,
    airframe_work,
    hub_motion_kernel,
)


def test_airframe_frame_is_bit_identical_to_step_derivs_hub_motion():
    ap = airframe_params(load_aircraft())
    x0 = S.new_state(vel_body=(30.0, 1.0, 2.0), rates=(0.05, -0.02, 0.1), lam_tr=0.05)
    hub = np.array([500.0, -200.0, -21500.0, 300.0, -800.0, 12000.0])
    wind, gust = np.array([3.0, -1.0, 0.5]), np.array([0.2, 0.0, -0.1])
    a = (x0.copy(), np.empty(S.N_STATE), np.empty(N_DIAG), np.empty(N_HUB_MOTION), airframe_work())
    b = (x0.copy(), np.empty(S.N_STATE), np.empty(N_DIAG), np.empty(N_HUB_MOTION), airframe_work())
    for _ in range(5):
        x, xdot, diag, hm, wk = a
        st = airframe_step(x, hub, 0.15, wind, gust, 0.0, ap, 0.005, wk, diag, xdot)
        st2 = airframe_derivs(x, hub, 0.15, wind, gust, 0.0, ap, xdot, diag, wk.scratch)
        hub_motion_kernel(x, xdot, wind, np.zeros(3), ap, hm)
        x, xdot, diag, hm, wk = b
        sts = airframe_frame(x, hub, 0.15, wind, gust, 0.0, ap, 0.005, wk, diag, xdot, np.zeros(3), hm)
        assert sts == (st, st2)
        for u, v in zip(a[:4], b[:4], strict=True):
            assert np.array_equal(u, v)
    assert not np.array_equal(a[0], x0)  # it moved
