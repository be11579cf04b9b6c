"""The bilinear model (DESIGN §2): analytic fit to the truth plant, identification, normal form."""
import numpy as np
import pytest

from hydro_plant import bilinear as B
from hydro_plant import parameters as P
from hydro_plant.identification.excitation import run_open_loop, step_experiments, valve_doublets

KEEL = P.load("keel_vo70")
DT = 1e-3


@pytest.fixture(scope="module")
def validation_runs():
    return step_experiments(KEEL, DT)


@pytest.mark.slow          # the step experiments cost 12 s: make test, not test-fast
def test_analytic_model_reproduces_the_load_pressure_step_responses(validation_runs):
    fit = B.validate(B.analytic(KEEL), validation_runs, DT)
    assert fit["load_pressure"] < 0.10          # issue 3: NRMSE below 10 % (measured 7.9 %)
    assert fit["angle"] < 0.05 and fit["speed"] < 0.10


def test_identification_recovers_a_known_bilinear_system():
    true = B.analytic(KEEL)
    u = valve_doublets(10.0, DT, seed=5, amplitude=(0.5, 2.0))
    x = true.simulate(u, np.zeros(3), DT)
    found = B.identify(u, x, DT)
    for mat in ("A", "N", "b"):
        truth, est = getattr(true, mat), getattr(found, mat)
        mask = truth != 0.0
        assert np.allclose(est[mask], truth[mask], rtol=0.02), mat
        assert np.all(np.abs(est[~mask]) <= 1e-6 * np.abs(truth).max()), mat


@pytest.mark.slow          # the step experiments cost 12 s: make test, not test-fast
def test_identification_from_noisy_truth_plant_data_predicts_held_out_steps(validation_runs):
    u = valve_doublets(20.0, DT, seed=1, amplitude=(0.5, 2.0))
    x = run_open_loop(KEEL, u, DT, sensor_noise=True, seed=1)
    fit = B.validate(B.identify(u, x, DT), validation_runs, DT)
    assert fit["load_pressure"] < 0.20          # measured 12.1 %: least squares on noisy data
    assert fit["angle"] < 0.05


def test_bilinear_term_switches_sign_with_the_valve_opening():
    model = B.analytic(KEEL)
    x = np.array([0.0, 0.0, 5.0e6])              # load pressure opposing positive motion
    gain_pos = model.derivative(x, +1.0)[2] - model.derivative(x, 0.0)[2]
    gain_neg = model.derivative(x, 0.0)[2] - model.derivative(x, -1.0)[2]
    # opening against the load gives less flow than opening with it (orifice law)
    assert 0.0 < gain_pos < gain_neg


def test_observer_normal_form_needs_the_load_pressure_measured():
    model = B.analytic(KEEL)
    n_y = model.output_injection()
    assert np.allclose(n_y @ model.C, model.N)
    angle_only = B.BilinearModel(A=model.A, N=model.N, b=model.b, C=np.array([[1.0, 0.0, 0.0]]))
    with pytest.raises(ValueError, match="not a function of the measured outputs"):
        angle_only.output_injection()
