"""The activation problem: trials and OpenSim loaders, the collocation, fits, trade-off."""

import dataclasses
import json
import re
import shutil

import numpy as np
import pytest
from helpers import FIXTURES, REPO

from srs_drake.cli import main
from srs_drake.fit import condensed
from srs_drake.fit.problem import ActivationProblem, FitError, FitOptions
from srs_drake.fit.run import FitRequest, load_trial, read_activations, run_fit
from srs_drake.fit.tradeoff import corner
from srs_drake.fit.trial import load_opensim_trial, trial_from_kinematics
from srs_drake.musculoskeletal.model_files import load_model_description
from srs_drake.musculoskeletal.plant import load_model
from srs_drake.opensim_tables import TrialFileError, read_table

TRIAL_DIR = FIXTURES / "opensim_trial"
COORDS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")


@pytest.fixture(scope="module")
def standing():
    return load_model_description("standing2d")


@pytest.fixture(scope="module")
def backward(standing):
    return load_trial(FitRequest(trial="synthetic-backward"), standing)


@pytest.fixture(scope="module")
def problem(standing, backward):
    return ActivationProblem(backward, standing.muscle_parameters, FitOptions())


# -- SNOPT's own report -----------------------------------------------------------

_LOG_HEADER = ["Itns", "Major", "Minors"]
_LOG_ROW = re.compile(r"^\s*(\d+)\s+(\d+)\s+\d+\s")
_INFO = re.compile(r"^\s*SNOPT[A-Z]?\s+INFO\s+(\d+)")


def keep_snopt_print_files(monkeypatch, folder):
    """Keep the print files ``srs_drake.snopt.solve`` asks SNOPT for (normally deleted) in
    numbered subfolders of ``folder``; returns a function listing them in solve order."""
    import contextlib
    import itertools
    import types

    from srs_drake import snopt

    counter = itertools.count()

    @contextlib.contextmanager
    def kept(prefix=""):
        sub = folder / f"{next(counter):04d}"
        sub.mkdir(parents=True)
        yield str(sub)

    monkeypatch.setattr(snopt, "tempfile", types.SimpleNamespace(TemporaryDirectory=kept))
    return lambda: sorted(folder.glob("*/snopt.out"))


def print_file_counts(path):
    """What SNOPT's print file says, read from its iteration log (not from the summary
    lines ``srs_drake.snopt`` parses): the last log row's cumulative iteration count (the
    minor iterations) and major iteration, and the INFO code."""
    rows, info, in_log = [], None, False
    for line in path.read_text(errors="replace").splitlines():
        if line.split()[:3] == _LOG_HEADER:
            in_log = True
        elif in_log and (m := _LOG_ROW.match(line)):
            rows.append((int(m.group(1)), int(m.group(2))))
        elif m := _INFO.match(line):
            info, in_log = int(m.group(1)), False
    assert rows and info is not None, path
    minors, majors = rows[-1]
    return {"major_iterations": majors, "minor_iterations": minors, "exit_code": info}


def test_snopt_report_counts_are_snopts_own():
    """``srs_drake.snopt.solve`` reports SNOPT's own counts: on the Rosenbrock function from
    (-1.2, 1) SNOPT needs K > 3 major iterations; allowed K it finishes (INFO 1) after K,
    allowed K - 1 or 3 it stops at that limit (INFO 32, major iteration limit) after
    exactly that many; every count is the one of SNOPT's iteration log."""
    from pydrake.solvers import MathematicalProgram

    from srs_drake import snopt

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    prog.AddCost((1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2)
    start = np.array([-1.2, 1.0])
    _, free = snopt.solve(prog, start)
    assert free.success and free.exit_code == 1
    k = free.major_iterations
    assert k > 3 and free.minor_iterations >= k
    for limit, success, code in ((k, True, 1), (k - 1, False, 32), (3, False, 32)):
        result, report = snopt.solve(prog, start, (("Major iterations limit", limit),))
        assert (report.success, report.exit_code, report.major_iterations) == \
            (success, code, limit), limit
        assert report.exit_code == result.get_solver_details().info
    assert report.status == "kIterationLimit" and report.minor_iterations >= 3


def test_reported_counts_are_those_of_the_print_file(tmp_path, monkeypatch):
    """The counts in a report are the print file's (iteration log and INFO line)."""
    from pydrake.solvers import MathematicalProgram

    from srs_drake import snopt

    listed = keep_snopt_print_files(monkeypatch, tmp_path)
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    prog.AddCost((1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2)
    prog.AddConstraint(x[0] + x[1] <= 1.5)
    reports = [snopt.solve(prog, np.array([-1.2, 1.0]), (("Major iterations limit", n),))[1]
               for n in (2, 5, 1000)]
    files = listed()
    assert len(files) == 3
    for report, path in zip(reports, files):
        counts = print_file_counts(path)
        assert {k: getattr(report, k) for k in counts} == counts


# -- OpenSim files -------------------------------------------------------------


def test_loads_files_written_by_opensim(standing):
    """Fixture files written by OpenSim 4.6 (reference/make_opensim_trial_files.py)."""
    trial = load_opensim_trial(TRIAL_DIR, standing.muscle_names, COORDS)
    assert trial.time.size == 101 and trial.time[-1] == pytest.approx(0.1)
    ik = read_table(TRIAL_DIR / "ik.mot")
    assert ik.in_degrees
    np.testing.assert_allclose(trial.kinematics["knee_angle_r"],
                               np.radians(ik.column("knee_angle_r")))
    id_table = read_table(TRIAL_DIR / "id.sto")
    np.testing.assert_array_equal(trial.id_torques[:, 2], id_table.column("ankle_angle_r_moment"))
    soleus = standing.muscle_names.index("soleus_r")
    assert trial.moment_arms[0, soleus, 2] == pytest.approx(-0.0464, abs=5e-4)
    assert trial.mtu_length[0, soleus] == pytest.approx(
        read_table(next(TRIAL_DIR.glob("*_Length.sto"))).column("soleus_r")[0])


def _copy(tmp_path):
    folder = tmp_path / "trial"
    shutil.copytree(TRIAL_DIR, folder)
    return folder


def _edit(path, transform):
    path.write_text(transform(path.read_text()))


def test_bad_trial_files(tmp_path, standing):
    names = standing.muscle_names
    folder = _copy(tmp_path)
    length = next(folder.glob("*_Length.sto"))
    _edit(length, lambda s: s.replace("soleus_r", "soleus_x"))
    with pytest.raises(TrialFileError, match=r"_Length.sto: missing column 'soleus_r'"):
        load_opensim_trial(folder, names, COORDS)

    folder = _copy(tmp_path / "b")
    arm = next(folder.glob("*_MomentArm_knee_angle_r.sto"))
    _edit(arm, lambda s: s.rstrip("\n").rsplit("\n", 1)[0] + "\n")
    with pytest.raises(TrialFileError,
                       match=r"time grids differ: id.sto .*_MomentArm_knee_angle_r.sto has 100"):
        load_opensim_trial(folder, names, COORDS)

    folder = _copy(tmp_path / "c")
    _edit(folder / "ik.mot", lambda s: s.replace("inDegrees=yes\n", ""))
    with pytest.raises(TrialFileError, match=r"ik.mot: the header has no 'inDegrees'"):
        load_opensim_trial(folder, names, COORDS)

    folder = _copy(tmp_path / "d")
    lines = (folder / "id.sto").read_text().splitlines()
    header_end = lines.index("endheader")
    labels = lines[header_end + 1].split("\t")
    k = labels.index("knee_angle_r_moment")
    row = lines[header_end + 5].split("\t")
    row[k] = "nan"
    lines[header_end + 5] = "\t".join(row)
    (folder / "id.sto").write_text("\n".join(lines) + "\n")
    with pytest.raises(TrialFileError, match=r"id.sto: column 'knee_angle_r_moment' is not "
                                             r"finite at time 0.003"):
        load_opensim_trial(folder, names, COORDS)

    folder = _copy(tmp_path / "e")
    next(folder.glob("*_MomentArm_ankle_angle_r.sto")).unlink()
    with pytest.raises(TrialFileError, match="no Muscle Analysis moment-arm file for coordinate "
                                             "'ankle_angle_r'"):
        load_opensim_trial(folder, names, COORDS)


def test_trial_from_kinematics_reproduces_the_simulated_torques(backward):
    """ID torques from the splined synthetic kinematics (plant inverse dynamics) against the
    simulation's muscle torques, which are its true joint torques."""
    model = load_model("standing2d")
    rebuilt = trial_from_kinematics(model, backward.time, backward.kinematics,
                                    platform_acceleration=backward.platform["acceleration"])
    np.testing.assert_allclose(rebuilt.mtu_length, backward.mtu_length, atol=1e-12)
    inner = slice(2, -2)  # the spline's end conditions
    err = np.abs(rebuilt.id_torques[inner] - backward.id_torques[inner]).max()
    assert err < 0.01 * np.abs(backward.id_torques).max()


# -- the collocation -----------------------------------------------------------


def test_linear_defects_equal_direct_collocation_constraint(problem):
    """The replaced DirectCollocationConstraint is 3/(2h) times the linear defect."""
    from pydrake.planning import DirectCollocation

    n, h = problem.N, problem.h
    dircol = DirectCollocation(problem._system, problem._system.CreateDefaultContext(), 3, h, h)
    binding = next(b for b in dircol.prog().GetAllConstraints()
                   if type(b.evaluator()).__name__ == "DirectCollocationConstraint")
    rng = np.random.default_rng(0)
    x0, x1, u0, u1 = (rng.normal(size=n) for _ in range(4))
    # The binding's variables are [h, x0, x1, u0, u1] (Drake's DirectCollocation).
    assert binding.variables().size == 1 + 4 * n
    theirs = binding.evaluator().Eval(np.r_[h, x0, x1, u0, u1])
    ours = (x1 - x0) / h - 0.5 * (u0 + u1)
    np.testing.assert_allclose(theirs, 1.5 * ours, rtol=1e-12, atol=1e-12)


def test_march_solves_the_full_program(problem):
    a = np.clip(np.full(problem.N, 0.04), 0, 0.3)
    off = np.linspace(-0.3, 0.3, problem.N)
    m = condensed.march(problem, a, off)
    x = problem.full_vector(a, off, m)
    worst = 0.0
    for b in problem.prog.GetAllConstraints():
        idx = [problem.prog.FindDecisionVariableIndex(v) for v in b.variables()]
        value = b.evaluator().Eval(x[idx])
        lo, hi = b.evaluator().lower_bound(), b.evaluator().upper_bound()
        worst = max(worst, float(np.max(np.maximum(np.maximum(lo - value, value - hi), 0.0))))
    assert worst < 1e-9
    # Sensitivities against central differences.
    e, J, _ = condensed.residuals(problem, a, off, 0.01)
    x0 = np.r_[a, off]
    for i in (3, 7, problem.N + 2):
        step = np.zeros_like(x0)
        step[i] = 1e-6
        up = condensed.residuals(problem, (x0 + step)[:problem.N], (x0 + step)[problem.N:], 0.01)
        dn = condensed.residuals(problem, (x0 - step)[:problem.N], (x0 - step)[problem.N:], 0.01)
        np.testing.assert_allclose(J[:, i], (up[0] - dn[0]) / 2e-6, atol=1e-6 * np.abs(J).max())


def test_all_knots_newton_equals_the_knot_by_knot_march(problem, monkeypatch):
    """From a neighbouring march, all knots are solved together (condensed module doc); the
    forces and sensitivities are those of the knot-by-knot march from scratch."""
    a = np.full(problem.N, 0.04)
    off = np.linspace(-0.3, 0.3, problem.N)
    near = condensed.march(problem, a * 1.3, off + 0.2)
    outcomes = []
    newton = condensed._newton_all_knots
    monkeypatch.setattr(condensed, "_newton_all_knots",
                        lambda *args: outcomes.append(newton(*args)) or outcomes[-1])
    together = condensed.march(problem, a, off, previous=near)
    assert len(outcomes) == 1 and outcomes[0] is not None  # no fallback to knot by knot
    alone = condensed.march(problem, a, off)
    np.testing.assert_allclose(together.F, alone.F, rtol=0, atol=1e-9)
    np.testing.assert_allclose(together.dF, alone.dF, rtol=0, atol=1e-9 / problem.h)
    np.testing.assert_allclose(together.S, alone.S, rtol=1e-6, atol=1e-9 * np.abs(alone.S).max())


# -- fits ----------------------------------------------------------------------


def test_recovery_and_consistency(backward):
    """Consistency check, not an independent reference (the trial is made by the package's
    own model): manufactured trial (forward simulation at known activations, SRS on): the SRS
    fit with
    w = 0 recovers the torques within 1 % RMS, and forward-simulating the muscles at the found
    activations along the optimized MTU lengths reproduces the collocation within 1 %. The
    activations within 8 %: at w = 0 they trade with the MTU offsets along a flat valley
    (optimal costs about 1e-13, optima up to 0.85 mm of offset apart, issue 20's
    multistart measurements), so the point found depends on the start (7 % from the cold
    start on the one active muscle farthest off)."""
    outcome = run_fit(FitRequest(trial="synthetic-backward", weight=0.0))
    s = outcome.solution
    assert s.status == "converged" and s.snopt.success
    rms_id = np.sqrt(np.mean(s.id_torques ** 2))
    assert np.sqrt(np.mean((s.torques - s.id_torques) ** 2)) < 0.01 * rms_id
    true = np.array([backward.meta["true_activations"][m] for m in backward.muscles])
    active = true > 0.02
    np.testing.assert_allclose(s.activations[active], true[active], rtol=0.08)
    assert outcome.consistency["tendon_force_relative_rms"] < 0.01
    assert outcome.consistency["torque_relative_rms"] < 0.01


def test_srs_fits_the_srs_trial_better_than_plain_hill():
    srs = run_fit(FitRequest(trial="synthetic-backward", weight=0.01, check_consistency=False))
    plain = run_fit(FitRequest(trial="synthetic-backward", weight=0.01, srs=False,
                               check_consistency=False))
    assert np.mean(srs.solution.rmse) < 0.2 * np.mean(plain.solution.rmse)


def test_failed_solve_is_an_error(problem):
    """A certification SNOPT does not finish is an error; so is an uncertified solve
    whose reduced-space solver stops at its iteration limit."""
    start = problem.solve(0.01, certify=False)
    # A point far from the solution, which one major iteration cannot certify.
    bad = dataclasses.replace(start, activations=np.full(problem.N, 0.2),
                              mtu_offset_mm=np.full(problem.N, 0.4))
    problem.options = FitOptions(major_iterations_limit=1)
    try:
        with pytest.raises(FitError, match="SNOPT did not converge .* exit code"):
            problem.certify(bad)
    finally:
        problem.options = FitOptions()
    stopped = problem.solve(0.01, certify=False, max_iterations=1,
                            start=(np.full(problem.N, 0.2), np.zeros(problem.N)))
    assert stopped.status == "iteration_limit" and not stopped.converged
    # Certified, SNOPT judges; the reduced solver's own status stays on record.
    judged = problem.solve(0.01, max_iterations=1, start=(np.full(problem.N, 0.2),
                                                          np.zeros(problem.N)))
    assert judged.reduced_status == "iteration_limit"
    assert judged.status == "converged" and judged.snopt.success
    assert judged.solver_report()["reduced_space"]["status"] == "iteration_limit"


def test_tradeoff_reports_a_failed_point(tmp_path, monkeypatch):
    """A sweep point that does not converge is kept with its status, counted, left out of
    the pick, and written to tradeoff.csv and summary.json (forced failure)."""
    from srs_drake.fit import run as fit_run
    from srs_drake.fit.problem import ActivationProblem

    original = ActivationProblem.solve
    calls = {"n": 0}

    def solve_with_one_failure(self, weight, **kwargs):
        calls["n"] += 1
        if calls["n"] == 4:  # the fourth weight: one iteration only, from far away
            kwargs.update(max_iterations=1, start=(np.full(self.N, 0.25),
                                                   np.zeros(self.N)), previous=None)
        return original(self, weight, **kwargs)

    monkeypatch.setattr(ActivationProblem, "solve", solve_with_one_failure)
    listed = keep_snopt_print_files(monkeypatch, tmp_path / "snopt")
    outcome = fit_run.run_fit(FitRequest(trial="synthetic-backward", check_consistency=False))
    t = outcome.tradeoff
    assert len(t.failed) == 1 and t.failed[0].status == "iteration_limit"
    assert t.failed[0].snopt is None  # not certified: the sweep's points are not
    assert t.solutions[3].status == "iteration_limit" and t.pick != 3
    assert np.isnan(t.curvature[3]) and t.chosen.converged
    # The pick is certified, and its report is SNOPT's: the last print file (the pick's
    # certification comes after the sweep) says the same exit code and counts.
    report = t.chosen.snopt
    assert report.success and report.exit_code == 1
    counts = print_file_counts(listed()[-1])
    assert {k: getattr(report, k) for k in counts} == counts
    paths = fit_run.write_fit_outputs(outcome, tmp_path)
    rows = paths["tradeoff_csv"].read_text().splitlines()
    header = rows[0].split(",")
    status = [r.split(",")[header.index("status")] for r in rows[1:]]
    assert status.count("iteration_limit") == 1 and status.count("converged") == 19
    summary = json.loads(paths["summary"].read_text())
    assert summary["tradeoff"]["reduced_converged"] == 19
    assert summary["tradeoff"]["failed"][0]["status"] == "iteration_limit"
    # SNOPT saw the pick alone (tradeoff module doc).
    assert summary["tradeoff"]["snopt_certified"] == 1
    assert summary["tradeoff"]["snopt_certified_weights"] == [t.chosen.weight]


def test_corner_of_an_l_curve():
    w = np.logspace(2, -4, 13)
    effort = 1.0 / (1.0 + w)  # rises as w falls, then saturates
    error = 1e-3 + w ** 2 / (1.0 + w ** 2)  # falls steeply, then flattens at 1e-3
    pick, kappa = corner(effort, error, w)
    assert 0 < pick < 12
    assert 1e-2 < w[pick] < 1.0


def test_tradeoff_sweep_and_cli_files(tmp_path, capsys, monkeypatch):
    out = tmp_path / "fit"
    listed = keep_snopt_print_files(monkeypatch, tmp_path / "snopt")
    assert main(["fit", "--trial", "synthetic-backward", "--out", str(out)]) == 0
    certification = print_file_counts(listed()[-1])  # the pick's, the fit's last solve
    monkeypatch.undo()
    summary = json.loads((out / "summary.json").read_text())
    for key in ("rmse_nm", "weight", "solver", "status", "mean_activation", "curve_set",
                "min_tendon_force_N", "tradeoff"):
        assert key in summary
    assert set(summary["rmse_nm"]) == {*COORDS, "mean"}
    assert summary["synthetic"] is True and "synthetic" in summary["trial"]
    assert summary["status"] == "converged" and summary["curve_set"] == "degroote2016"
    # Each solver under its own name: the reduced-space iterations and SNOPT's own
    # exit code and iteration counts (read from its print file).
    solver = summary["solver"]
    assert solver["reduced_space"]["status"] == "converged"
    assert solver["reduced_space"]["iterations"] >= 1
    assert solver["snopt"]["exit_code"] == 1 and solver["snopt"]["success"] is True
    assert {k: solver["snopt"][k] for k in certification} == certification
    assert solver["snopt"]["minor_iterations"] >= 1
    assert solver["solve_seconds"] == pytest.approx(solver["reduced_space"]["seconds"]
                                                    + solver["snopt"]["seconds"])
    # The sweep's time and the pick's certification are reported apart.
    assert summary["tradeoff"]["sweep_seconds"] > summary["tradeoff"]["pick_certification_seconds"]
    assert summary["tradeoff"]["points"] == 20
    assert min(summary["min_tendon_force_N"].values()) >= 0.0
    rows = (out / "tradeoff.csv").read_text().splitlines()
    assert len(rows) == 21 and rows[0].startswith("weight,effort,tracking_cost")
    assert "status" in rows[0].split(",")
    activations = (out / "activations.csv").read_text().splitlines()
    assert activations[0] == "muscle,activation" and len(activations) == 10
    assert (out / "torques.csv").read_text().splitlines()[0].startswith(
        "time,hip_flexion_r_id_Nm,hip_flexion_r_sim_Nm")
    for png in ("fit.png", "tradeoff.png"):
        assert (out / png).stat().st_size > 10_000
    # The perturbation can start from these activations.
    perturb = tmp_path / "perturb"
    assert main(["perturb", "--activations", str(out / "activations.csv"), "--duration",
                 "0.02", "--out", str(perturb)]) == 0
    used = json.loads((perturb / "summary.json").read_text())["baseline_activations"]
    np.testing.assert_allclose(list(used.values()),
                               [float(line.split(",")[1]) for line in activations[1:]])


def test_fit_cli_errors(tmp_path, capsys):
    assert main(["fit", "--trial", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    assert "neither a built-in trial" in capsys.readouterr().err
    bad = tmp_path / "a.csv"
    bad.write_text("muscle,activation\nsoleus_r,0.1\n")
    with pytest.raises(ValueError, match="no activation for muscle 'hamstrings_r'"):
        read_activations(bad, load_model_description("standing2d").muscle_names)


def test_fit_on_opensim_files(tmp_path):
    """A folder of OpenSim outputs runs through the fit (numbers are a hanging two-legged
    model's, so only the run itself is checked)."""
    outcome = run_fit(FitRequest(trial=str(TRIAL_DIR), weight=1.0, window=0.03,
                                 check_consistency=False))
    assert outcome.trial.synthetic is False
    assert outcome.solution.status == "converged"
    assert outcome.solution.snopt.success
    assert np.all(np.isfinite(outcome.solution.rmse))


def test_ambiguous_folder_lists_candidates_and_files_choose(tmp_path, standing):
    """Two candidates for one role are an error listing them; explicit files choose. A
    ground-reaction .mot (no coordinate columns) is not taken for the IK."""
    names = standing.muscle_names
    folder = _copy(tmp_path)
    shutil.copy(folder / "id.sto", folder / "id_unfiltered.sto")
    with pytest.raises(TrialFileError, match=r"2 candidate Inverse Dynamics files: id.sto, "
                                             r"id_unfiltered.sto; choose one with --id"):
        load_opensim_trial(folder, names, COORDS)
    trial = load_opensim_trial(folder, names, COORDS, files={"id": "id_unfiltered.sto"})
    assert trial.meta["files"][0]["file"].endswith("id_unfiltered.sto")
    length = next(folder.glob("*_Length.sto"))
    shutil.copy(length, folder / "other_MuscleAnalysis_Length.sto")
    with pytest.raises(TrialFileError, match=r"2 candidate Muscle Analysis length files: .*"
                                             r"--lengths"):
        load_opensim_trial(folder, names, COORDS, files={"id": "id.sto"})
    (folder / "walk_grf.mot").write_text(
        "walk_grf.mot\nversion=1\nnRows=2\nnColumns=3\ninDegrees=no\nendheader\n"
        "time\tground_force_vx\tground_force_vy\n0\t1\t2\n0.1\t1\t2\n")
    trial = load_opensim_trial(folder, names, COORDS,
                               files={"id": "id.sto", "lengths": length.name})
    assert "knee_angle_r" in trial.kinematics  # from ik.mot, not walk_grf.mot
    roles = {r["role"]: r for r in trial.meta["files"]}
    assert roles["inverse kinematics"]["file"].endswith("ik.mot")
    import hashlib

    assert roles["inverse dynamics"]["sha256"] == hashlib.sha256(
        (folder / "id.sto").read_bytes()).hexdigest()


def test_window_start_and_tolerance(standing):
    """--start places the window inside the trial; a window ending within a hundredth of a
    sample of the trial's end fits, a longer one is refused with the spans in full."""
    trial = load_opensim_trial(TRIAL_DIR, standing.muscle_names, COORDS)
    params = standing.muscle_parameters
    late = ActivationProblem(trial, params, FitOptions(window=0.05, start=0.04))
    assert late.times[0] == pytest.approx(0.04) and late.times[-1] == pytest.approx(0.09)
    np.testing.assert_allclose(late.id_torques[0],
                               trial.resample(np.array([0.04, 0.05])).id_torques[0])
    edge = ActivationProblem(trial, params, FitOptions(window=0.1 + 5e-6))
    assert edge.times[-1] == trial.time[-1]
    with pytest.raises(ValueError, match=r"covers 0.0 to 0.1 s; the window 0.1 s from 0.02 s "
                                         r"needs 0.02 to 0.12000000000000001 s"):
        ActivationProblem(trial, params, FitOptions(window=0.1, start=0.02))


def test_bounds_are_options_and_active_bounds_are_reported(tmp_path, capsys):
    """--max-activation and --length-tolerance-mm reach the problem; every bound active at
    the solution is named per muscle on stdout and in summary.json."""
    out = tmp_path / "fit"
    assert main(["fit", "--trial", "opensim-backward", "--no-srs", "--weight", "0", "--window",
                 "0.05", "--max-activation", "0.2", "--length-tolerance-mm", "0.3", "--out",
                 str(out)]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["bounds"] == {"activation": [0.01, 0.2], "mtu_length_tolerance_mm": 0.3}
    active = summary["active_bounds"]
    floor = [m for m, a in summary["activations"].items() if a <= 0.01 + 1e-6]
    assert floor and all(any("minimum" in b for b in active[m]) for m in floor)
    offsets = summary["mtu_length_offsets_mm"]
    assert max(abs(v) for v in offsets.values()) <= 0.3 + 1e-9
    at_tolerance = [m for m, v in offsets.items() if abs(v) >= 0.3 - 1e-6]
    assert all(any("0.3 mm" in b for b in active[m]) for m in at_tolerance)
    assert f"active bounds ({len(active)} of 9 muscles)" in printed
    assert summary["request"]["max_activation"] == 0.2
    with pytest.raises(ValueError, match="max_activation must be at most 1"):
        FitOptions(max_activation=1.5)


def test_onset_isometric_warns_on_a_moving_trial_and_steady_fits_it(standing):
    """The fixture trial moves at t0 (ankles oscillating at 10 Hz): an isometric onset
    warns naming the muscles; a steady onset starts with dF~T/dt = 0 and its forward
    simulation from that state reproduces the collocation (consistency check)."""
    trial = load_opensim_trial(TRIAL_DIR, standing.muscle_names, COORDS)
    params = standing.muscle_parameters
    with pytest.warns(UserWarning, match=r"MTUs move at the window's start \(.*soleus_r .*mm/s"):
        iso = ActivationProblem(trial, params, FitOptions(window=0.03))
    assert iso.warnings
    steady = ActivationProblem(trial, params, FitOptions(window=0.03, onset="steady"))
    assert steady.warnings == []
    solution = steady.solve(1.0)
    assert solution.converged
    np.testing.assert_allclose(solution.march.dF[0], 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="unknown onset 'moving'"):
        FitOptions(onset="moving")
    outcome = run_fit(FitRequest(trial=str(TRIAL_DIR), weight=1.0, window=0.03,
                                 onset="steady"))
    assert outcome.consistency["torque_relative_rms"] < 0.01


def test_one_leg_and_two_leg_standing_models(tmp_path, capsys):
    """Both standing models are built in: standing2d stands for two legs (forces doubled),
    standing2d_one_leg for one; the fit summary says which it used."""
    two = load_model_description("standing2d").muscle_parameters
    one = load_model_description("standing2d_one_leg").muscle_parameters
    np.testing.assert_allclose(two.max_isometric_force, 2.0 * one.max_isometric_force)
    out = tmp_path / "fit"
    assert main(["fit", "--trial", "opensim-backward", "--model", "standing2d", "--no-srs",
                 "--weight", "0", "--window", "0.02", "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["model_legs"].startswith("two legs")
    from srs_drake.fit.run import model_legs

    assert model_legs("standing2d_one_leg").startswith("one leg")


WALKING_DIR = REPO / "srs_drake" / "data" / "subject01_walk1"


def test_walking_folder_as_opensim_writes_it(tmp_path, capsys):
    """A folder written by OpenSim's tools (reference/make_opensim_walking_trial_files.py):
    ID with 6 Hz-filtered times (1e-6 s off the IK's), MuscleAnalysis at 100 Hz against ID's
    60 Hz. ``--start`` places a 50 ms window inside; the MuscleAnalysis is interpolated onto
    the ID grid; the files and their sha256 are recorded. The scaled subject's own model
    agrees with the recorded lengths; the generic leg3d model does not, and says so."""
    out = tmp_path / "walk"
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["fit", "--trial", str(WALKING_DIR), "--model", "subject01_leg3d",
                     "--start", "0.95", "--window", "0.05", "--onset", "steady", "--no-srs",
                     "--weight", "1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "converged" and summary["onset"] == "steady"
    assert summary["window_s"] == pytest.approx([0.95, 1.0])
    roles = {r["role"] for r in summary["trial_files"]}
    assert {"inverse dynamics", "muscle analysis lengths", "inverse kinematics"} <= roles
    assert all(len(r["sha256"]) == 64 for r in summary["trial_files"])
    # The subject's own model made these lengths: no mismatch warning (the isometric-onset
    # warning does not apply either: the onset is steady).
    assert not [w for w in caught if "recorded MTU lengths" in str(w.message)]
    from srs_drake.fit.checks import length_mismatch
    from srs_drake.musculoskeletal.model_files import load_model_description as describe

    trial = load_opensim_trial(WALKING_DIR, describe("subject01_leg3d").muscle_names,
                               load_model("subject01_leg3d").free_coordinates())
    assert trial.time.size == 49  # the ID grid: 0.6-1.4 s at 60 Hz
    generic = length_mismatch(trial, load_model("leg3d"))
    subject = length_mismatch(trial, load_model("subject01_leg3d"))
    assert sum(v > 2e-3 for v in generic.values()) > 30
    # The subject's model has OpenSim's lengths at the trial's poses: print rounding of the
    # files plus the interpolation from 100 Hz onto the ID grid.
    assert max(subject.values()) < 1e-5
    # So are its moment arms (OpenSim's Muscle Analysis against MusclePaths: 1.1e-7 m).
    from srs_drake.fit.checks import path_mismatch

    assert max(path_mismatch(trial, load_model("subject01_leg3d"))[1].values()) < 1e-5
    with pytest.warns(UserWarning, match=r"differ from model leg3d's .* for \d+ of 43 muscles"):
        from srs_drake.fit.checks import check_trial_against_model

        check_trial_against_model(trial.select(coordinates=trial.coordinates[:5]),
                                  load_model("leg3d"))


def test_ik_and_id_only_folder_uses_the_model(tmp_path):
    """Without Muscle Analysis files the MTU lengths and moment arms come from the model at
    the IK poses, checked against OpenSim's Muscle Analysis of the same trial: within 1e-6 m
    at the samples the files share, within 0.2 mm (interpolation) elsewhere."""
    folder = tmp_path / "ik_id"
    folder.mkdir()
    for name in ("ik.mot", "id.sto"):
        shutil.copy(WALKING_DIR / name, folder / name)
    coords = load_model("subject01_leg3d").free_coordinates()
    description = load_model_description("subject01_leg3d")
    names = description.muscle_names
    with pytest.raises(TrialFileError, match="no Muscle Analysis files, and no model given"):
        load_opensim_trial(folder, names, coords)
    computed = load_opensim_trial(folder, names, coords, model=load_model("subject01_leg3d"))
    recorded = load_opensim_trial(WALKING_DIR, names, coords)
    assert "MusclePaths" in computed.meta["lengths_and_moment_arms"]
    upper = list(range(len(names)))
    # Every third ID row (every 50 ms) is also a Muscle Analysis row; between them the
    # recorded values are interpolated (the fixture's 100 Hz poses were resampled linearly).
    same = slice(0, None, 3)
    np.testing.assert_allclose(computed.mtu_length[same][:, upper],
                               recorded.mtu_length[same][:, upper], atol=1e-6)
    np.testing.assert_allclose(computed.moment_arms[same][:, upper],
                               recorded.moment_arms[same][:, upper], atol=1e-6)
    np.testing.assert_allclose(computed.mtu_length[:, upper], recorded.mtu_length[:, upper],
                               atol=2e-4)
    assert np.max(np.abs(computed.mtu_length - recorded.mtu_length)) < 1e-3  # issue 9: 1 mm
    outcome = run_fit(FitRequest(trial=str(folder), model="subject01_leg3d", start=0.95,
                                 window=0.03, onset="steady", srs=False, weight=1.0,
                                 check_consistency=False))
    assert outcome.solution.converged
