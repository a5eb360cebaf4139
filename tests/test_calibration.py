"""The Gazebo-log calibration: the log reader's checks, the scores by hand, the command end to end."""

import json
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest

from barn_eval.cli import main
from barn_eval.results import calibration as C

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = Path(__file__).resolve().parent / "fixtures" / "barn_sample"


def _runs(spec):
    """{world: 'SSCT'} -> runs (S success 30 s, C collision, T timeout)."""
    out = []
    for w, s in spec.items():
        for ch in s:
            out.append(C.Run(w, ch == "S", ch == "C", ch == "T", 30.0 if ch == "S" else 0.0))
    return out


def test_scores_by_hand():
    ref = _runs({1: "SSSS", 2: "SSTT", 3: "TTTT"})
    sim = _runs({1: "SSSC", 2: "SSSS", 3: "STTT"})
    c = C.compare(sim, ref, [1, 2, 3])
    # per-world success fractions: sim 0.75, 1.0, 0.25 against 1.0, 0.5, 0.0
    assert c["mad"] == pytest.approx((0.25 + 0.5 + 0.25) / 3)
    assert c["mad_constant_guess"] == pytest.approx((0.0 + 0.5 + 1.0) / 3)
    a, b = np.array([0.75, 1.0, 0.25]), np.array([1.0, 0.5, 0.0])
    assert c["pearson_r"] == pytest.approx(np.corrcoef(a, b)[0, 1])
    assert (c["sr"], c["cr"], c["to"]) == (8 / 12, 1 / 12, 3 / 12)
    assert (c["gazebo_sr"], c["gazebo_cr"]) == (6 / 12, 0.0)
    assert C.split_worlds([24, 0, 12, 36]) == ([0, 24], [12, 36])


def test_a_perfect_simulators_mad_by_hand():
    """Gazebo 1 of 2 in world 1, 2 of 2 in world 2. A simulator with Gazebo's probabilities, 2 runs a world:
    world 1 gives k = 0, 1, 2 with 1/4, 1/2, 1/4, |k/2 - 1/2| = 1/2, 0, 1/2: 1/4 against the log; against a
    fresh sample j of the same law, |k - j| / 2 averages (2 x 1/4 x 1/2 + ... ) = 3/8 (hand: sum over the nine
    (k, j) of P(k) P(j) |k - j| / 2). World 2 (p = 1) scores 0 either way; a one-outcome simulator at best 1/2
    and 0."""
    ref = _runs({1: "ST", 2: "SS"})
    pm = C.perfect_simulator_mad(ref, [1, 2])
    pk = [0.25, 0.5, 0.25]
    fresh = sum(pk[k] * pk[j] * abs(k - j) / 2 for k in range(3) for j in range(3))
    assert fresh == pytest.approx(3 / 8)
    assert pm == pytest.approx({"worlds": 2, "against_log": 0.25 / 2, "against_new_log": fresh / 2,
                                "deterministic": 0.5 / 2})
    # ten simulated runs a world against the same two-run log
    ten = C.perfect_simulator_mad(ref, [1], runs=10)
    from math import comb
    assert ten["against_log"] == pytest.approx(sum(comb(10, k) / 2 ** 10 * abs(k / 10 - 0.5) for k in range(11)))


def _data(tmp_path, log_lines):
    d = tmp_path / "calib"
    shutil.copytree(SAMPLE, d)
    (d / C.LOG_NAME).write_text("".join(line + "\n" for line in log_lines))
    return d


@pytest.mark.parametrize("line,needle", [
    ("0 1 0 0 22.3", "expected 6 fields"),
    ("0 1 1 0 22.3 4.1", "exactly one of success, collided, timeout"),
    ("zero 1 0 0 22.3 4.1", "must be integers"),
    ("0 1 0 0 -5 4.1", "time must be a finite number"),
    ("999 1 0 0 22.3 4.1", "world 999 is not in the data folder"),
])
def test_bad_log_lines_are_named(tmp_path, line, needle):
    d = _data(tmp_path, ["0 1 0 0 22.3 4.18", line])
    with pytest.raises(C.CalibrationDataError, match=needle) as e:
        C.read_log(d, [0, 1])
    assert f"{C.LOG_NAME}:2" in str(e.value)


def test_calibrate_bad_log_exits_2_and_writes_nothing(tmp_path, capsys):
    ids = sorted(int(p.stem.split("_")[1]) for p in (SAMPLE / "worlds").glob("world_*.world"))
    d = _data(tmp_path, [f"{ids[0]} 1 0 0 22.3 4.18", "12345 1 0 0 22.3 4.1"])
    assert main(["calibrate", "--data", str(d), "--out", str(tmp_path / "out")]) == 2
    assert "world 12345 is not in the data folder" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_calibrate_end_to_end_on_two_worlds(tmp_path):
    ids = sorted(int(p.stem.split("_")[1]) for p in (SAMPLE / "worlds").glob("world_*.world"))[:2]
    d = _data(tmp_path, [f"{ids[0]} 1 0 0 30.0 4.0", f"{ids[0]} 0 0 1 100.0 0",
                         f"{ids[1]} 1 0 0 25.0 3.0", f"{ids[1]} 1 0 0 27.0 3.2"])
    for p in (d / "worlds").glob("world_*.world"):  # keep two worlds: a small, fast data folder
        if int(p.stem.split("_")[1]) not in ids:
            p.unlink()
            (d / "path_files" / f"path_{p.stem.split('_')[1]}.npy").unlink()
    out = tmp_path / "out"
    rc = main(["calibrate", "--data", str(d), "--out", str(out), "--planner", "eband", "--runs", "1",
                         "--search-runs", "1", "--workers", "1", "--param", "lag_s=0.05,0.3"])
    assert rc == 0
    chosen = json.loads((out / "chosen.json").read_text())
    assert chosen["fit_worlds"] == [ids[0]] and chosen["check_worlds"] == [ids[1]]
    assert chosen["values"]["lag_v_s"] == chosen["values"]["lag_w_s"] in (0.05, 0.3)
    assert chosen["all"]["gazebo_sr"] == 0.75 and chosen["all"]["runs"] == 2
    assert (out / "scatter.png").stat().st_size > 1000
    sweep = (out / "sweep.csv").read_text().splitlines()
    assert len(sweep) == 3  # header + the two candidates
    assert "| fit (1) |" in (out / "scores.md").read_text()
    # refuses an existing --out
    assert main(["calibrate", "--data", str(d), "--out", str(out)]) == 2




def test_make_calibrate_arguments_parse_as_the_script_did():
    """`make calibrate` calls the verb with the script's arguments; they parse to the same values."""
    from barn_eval.cli import build_parser

    text = (ROOT / "Makefile").read_text().split("\ncalibrate:", 1)[1].split("| tee", 1)[0]
    argv = shlex.split(text.replace("\\\n", " ").replace("$(CALIB_DATA)", "DATA"))
    assert argv[:3] == ["$(STAMP)", "$(BIN)/barn-eval", "calibrate"]
    a = build_parser().parse_args(argv[2:])
    assert (a.data, a.out, a.force, a.planner, a.speed, a.passes) == ("DATA", "results/calibration", True, "dwa", 0.5, 1)
    assert a.param == ["plan_latency_s=0.05,0,0.1"] and a.search_runs == 4 and a.runs == 10
    assert a.fixed == ["wheel_mu=0.5"] and a.set_name == "barn_real"


def test_searched_names_choose_the_drive():
    """A searched wheel_mu switches the kinematic response off; a kinematic field searched on the rigid
    preset switches the rigid drive off; either way the result is a valid gazebo profile."""
    from barn_eval.results.calibration_search import expand
    from barn_eval.sim.specs import profile_preset

    rigid = expand({"wheel_mu": 0.5, "plan_latency_s": 0.05})
    assert rigid["lag_v_s"] is None and rigid["turn_slip"] == 0.0 and rigid["wheel_mu"] == 0.5
    kin = expand({"lag_s": 0.15, "turn_slip": 0.2})
    assert kin == {"lag_v_s": 0.15, "lag_w_s": 0.15, "turn_slip": 0.2, "wheel_mu": None}
    assert expand({"plan_latency_s": 0.1}) == {"plan_latency_s": 0.1}
    for fields in (rigid, kin):
        p = profile_preset("gazebo").replace(**fields)
        assert (p.wheel_mu is None) == (fields is kin) and p.exact_drive is False
    with pytest.raises(ValueError, match="wheel_mu=none"):
        profile_preset("gazebo").replace(lag_v_s=0.15)
