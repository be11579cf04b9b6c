"""
The loop margins checked by python-control (issue 32): the same loop, an independent library.

`hydro_controller.margins` linearises the sampled loop at an operating point as the plant's
(Phi, Gamma, C) and the controller's (F, G, H, D) and computes its own frequency response
(`Linearised.loop_gain`), phase and delay margins (at the gain crossovers of that response)
and gain margins (on the closed loop's eigenvalues, as the gain at the valve input moves).
Here python-control (`control` 0.10.2) builds the loop from the same matrices as
``L = -K P`` (`control.ss`, `control.series`) and computes the margins itself.

Why the margins are compared on an FRD of a dense grid and not on the state-space model:
`control.stability_margins` of a discrete state-space system of this size falls back to its
'frd' method on a coarse grid of its own, and at the mismatch scenario's operating point it
reports a "crossover" at 18.4 rad/s with PM 0.07 deg and GM 0.13 dB, where |L| is far from 1
(the loop's one crossover is at 116.5 rad/s). On an FRD of the 2000-point grid from 0.01 rad/s
to Nyquist that the project uses, it finds that crossover, and every margin agrees.

Measured (mismatch, NEC, t = 3.16 s): responses equal to 2e-11 relative; PM 37.037 deg both,
the crossover 116.54 rad/s both, the delay margin 5.547 periods both, GM 6.005 dB both (ours
from the eigenvalues, python-control's from the phase crossover at 180.8 rad/s).
"""
import math

import control
import numpy as np
import pytest

from hydro_controller import margins
from hydro_plant.scenario import resolve


@pytest.fixture(scope="module")
def loop():
    sc = resolve("mismatch")
    (point,) = margins.operating_points(sc, "nec", [3.16])
    lin = margins.linearise(sc, "nec", point)
    T = sc.control_period
    plant = control.ss(lin.Phi, lin.Gamma, lin.C,
                       np.zeros((lin.C.shape[0], lin.Gamma.shape[1])), T)
    controller = control.ss(lin.F, lin.G, lin.H, lin.D, T)
    omega = np.logspace(-2, math.log10(math.pi / T), margins.FREQUENCIES)
    return lin, -control.series(plant, controller), omega


def test_python_control_s_loop_has_the_frequency_response_of_ours(loop):
    lin, loop_tf, omega = loop
    theirs = np.squeeze(loop_tf(np.exp(1j * omega * lin.control_period)))
    ours = lin.loop_gain(omega)
    assert np.max(np.abs(theirs - ours) / np.abs(ours)) < 1e-8          # measured 2e-11
    assert np.abs(ours[0]) > 10 and np.abs(ours[-1]) < 1                 # a crossover between


def test_python_control_finds_the_same_margins_on_a_dense_frd(loop):
    lin, loop_tf, omega = loop
    response = np.squeeze(loop_tf(np.exp(1j * omega * lin.control_period)))
    gm, pm, _, w_pc, w_gc, _ = control.stability_margins(
        control.frd(response, omega, dt=lin.control_period))
    ours = margins.margins(lin)
    assert ours.stable
    assert pm == pytest.approx(ours.phase_margin_deg, abs=0.05)          # 37.037 both
    assert w_gc == pytest.approx(ours.crossover_rad_s, rel=1e-4)         # 116.54 rad/s
    delay = math.radians(pm) / w_gc
    assert delay == pytest.approx(ours.delay_margin_s, rel=1e-3)         # 5.547 periods
    # two methods: the Nyquist plot's phase crossover and the closed loop's eigenvalues
    assert 20 * math.log10(gm) == pytest.approx(ours.gain_margin_dB, abs=0.01)   # 6.005 dB
    assert lin.control_period * w_pc < math.pi                          # below Nyquist
    # the rule's margins (GM >= 6 dB, PM >= 30 deg, delay >= 2 periods) hold by both counts
    assert 20 * math.log10(gm) >= 6.0 and pm >= 30.0 and delay / lin.control_period >= 2.0
