"""The sensors' noise is one seeded stream per sensor, however it is drawn (a read, a block)."""
import numpy as np

from hydro_plant.scenario import resolve
from hydro_plant.sensors import DRAW_BLOCK, HeelSensor, SensorModel


def test_a_joints_reads_and_blocks_take_the_one_stream_of_its_seed():
    """`draw` (256 reads drawn ahead) and `draw_noise` (the compiled sweep's) interleaved."""
    sensor = SensorModel(resolve("nominal").truth.drives[0], seed=9)
    reads = [sensor.draw().copy() for _ in range(DRAW_BLOCK + 44)]   # across a block's end
    block = sensor.draw_noise(500)
    more = [sensor.draw().copy() for _ in range(10)]
    stream = np.random.default_rng(9).standard_normal((DRAW_BLOCK + 554, 7))
    got = np.concatenate([np.array(reads), block, np.array(more)])
    assert np.array_equal(got, stream)


def test_the_heel_sensor_gives_step_k_the_kth_draw_whichever_steps_are_read():
    """A step read twice gets its draw again; steps skipped use up theirs."""
    sensor = HeelSensor(0.01, 0.0, seed=3)
    stream = np.random.default_rng(3).standard_normal(2000)
    steps = [0, 0, 1, 2, 7, 8, 8, 300, 301, 900, 901, 902, 1500]
    assert [sensor.noise_at(k) for k in steps] == [stream[k] for k in steps]
    assert np.array_equal(sensor.draw_noise(5), stream[1501:1506])
    assert sensor.noise_at(1506) == stream[1506]


def test_a_disabled_sensor_reads_the_truth():
    sensor = SensorModel(resolve("nominal").truth.drives[0], enabled=False)
    assert not sensor.draw().any() and not sensor.draw_noise(3).any()
    assert HeelSensor(0.01, 0.002, enabled=False).noise_at(5) == 0.0
