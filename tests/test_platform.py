"""Platform motion: the designed ramp-and-hold and measured trajectories from file."""

import numpy as np
import pytest

from srs_drake.perturbation.platform import G, RampAndHold, load_platform_trajectory


def test_default_design_meets_all_four_numbers():
    for direction in ("forward", "backward"):
        design = RampAndHold(direction=direction)
        got = design.check()
        for key, target in (("excursion", 0.12), ("peak_velocity", 0.30),
                            ("peak_acceleration", 0.45 * G), ("duration", 0.5)):
            assert got[key] == pytest.approx(target, rel=0.02), key
        end = design.trajectory().value(0.5)[0, 0]
        assert end == pytest.approx(0.12 if direction == "forward" else -0.12, abs=1e-12)


def test_trajectory_is_smooth_and_held():
    traj = RampAndHold().trajectory(hold_until=1.0)
    for order in (0, 1, 2):
        for t in traj.get_segment_times()[1:-1]:
            before = traj.EvalDerivative(t - 1e-9, order)[0, 0]
            after = traj.EvalDerivative(t + 1e-9, order)[0, 0]
            assert before == pytest.approx(after, abs=1e-6)
    assert traj.EvalDerivative(0.7, 1)[0, 0] == 0.0
    assert traj.EvalDerivative(0.0, 2)[0, 0] == 0.0  # starts from rest, zero acceleration


@pytest.mark.parametrize("kwargs, message", [
    ({"peak_acceleration": 2.0}, "peak acceleration 2 m/s\\^2 must lie between 3 and 6"),
    ({"duration": 0.3}, "needs a duration between 0.4 and 0.8 s"),
    ({"excursion": -1.0}, "excursion must be positive"),
    ({"direction": "sideways"}, "unknown direction 'sideways'"),
])
def test_impossible_designs_say_why(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RampAndHold(**kwargs).phases()


def _write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(str(v) for v in r)
                                                        for r in rows) + "\n")


def test_load_position_velocity_acceleration(tmp_path):
    design = RampAndHold(direction="forward").trajectory()
    t = np.linspace(0, 0.5, 251)
    x = np.array([design.value(ti)[0, 0] for ti in t])
    v = np.array([design.EvalDerivative(ti, 1)[0, 0] for ti in t])
    a = np.array([design.EvalDerivative(ti, 2)[0, 0] for ti in t])
    _write_csv(tmp_path / "pos.csv", ["time", "position"], zip(t, x))
    _write_csv(tmp_path / "vel.csv", ["time", "velocity"], zip(t, v))
    mot = tmp_path / "platform.mot"
    mot.write_text("platform\nversion=1\nnRows=251\nnColumns=2\ninDegrees=no\nendheader\n"
                   "time\tplatform_acceleration\n"
                   + "\n".join(f"{ti:.8f}\t{ai:.10f}" for ti, ai in zip(t, a)) + "\n")
    for name, tol in (("pos.csv", 1e-6), ("vel.csv", 2e-5), ("platform.mot", 2e-4)):
        traj = load_platform_trajectory(tmp_path / name)
        got = np.array([traj.value(ti)[0, 0] for ti in t])
        assert np.max(np.abs(got - x)) < tol, name


@pytest.mark.parametrize("content, message", [
    ("t,position\n0,0\n0.1,0.01\n", "missing column 'time'"),
    ("time,force\n0,0\n0.1,1\n", "missing a platform column"),
    ("time,position\n0,0\n0.2,0.01\n0.1,0.02\n", "'time' does not increase at row 3"),
    ("time,position\n0,0\n0.1,nan\n0.2,0.02\n", "column 'position' has a non-finite value"),
    ("time,position\n0,0\n0.1,abc\n", "not a number"),
])
def test_bad_platform_files(tmp_path, content, message):
    path = tmp_path / "p.csv"
    path.write_text(content)
    with pytest.raises(ValueError, match=f"p.csv: .*{message}"):
        load_platform_trajectory(path)
    with pytest.raises(ValueError, match="no such platform file"):
        load_platform_trajectory(tmp_path / "none.csv")
