"""One progress format for the four trainers (issue 11, part 4): barn_eval.training.progress, hand-checked."""

import io
import re

import pytest

from barn_eval.training.progress import TrainProgress, format_duration, format_progress

LINE = re.compile(r"^\[(\w+)\] ([\d,]+)/([\d,]+) steps (\d+\.\d)% \| (\S+) steps/s \| (\S+) elapsed \| (\S+) left"
                  r"( \| .+)?$")


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_format_duration():
    assert format_duration(0) == "0m00s"
    assert format_duration(434.4) == "7m14s"
    assert format_duration(3599.6) == "1h00m"
    assert format_duration(3725) == "1h02m"
    assert format_duration(float("nan")) == "?" and format_duration(-1) == "?"


def test_format_progress_hand_checked():
    # 134,000 steps left at 152 steps/s: 881.6 s = 14m42s
    assert format_progress("drl_nsuo", 66_000, 200_000, 434.0, 152.0, "SR 0.93 c 2.5") == (
        "[drl_nsuo] 66,000/200,000 steps 33.0% | 152 steps/s | 7m14s elapsed | 14m42s left | SR 0.93 c 2.5")
    assert format_progress("e2e", 66_000, 200_000, 434.0, 152.0, bar=10) == (
        "[e2e] [###.......] 66,000/200,000 steps 33.0% | 152 steps/s | 7m14s elapsed | 14m42s left")
    assert format_progress("drl_vo", 0, 100, 0.0, float("nan")) == (
        "[drl_vo] 0/100 steps 0.0% | ? steps/s | 0m00s elapsed | ? left")
    done = format_progress("ipaprec", 200_000, 200_000, 7200.0, 27.8)
    assert done == "[ipaprec] 200,000/200,000 steps 100.0% | 28 steps/s | 2h00m elapsed | 0m00s left"
    assert LINE.match(done) and LINE.match(format_progress("drl_nsuo", 5, 9, 1.0, 5.0, "warming up"))


def test_rate_and_time_left_use_the_last_minute():
    clock = Clock()
    bar = TrainProgress("drl_nsuo", 10_000, stream=io.StringIO(), clock=clock)
    for _ in range(120):  # two minutes at 20 steps/s (warm-up) ...
        clock.t += 1.0
        bar.update(bar.done + 20)
    for _ in range(120):  # ... then two at 5 steps/s (learning)
        clock.t += 1.0
        bar.update(bar.done + 5)
    assert bar.rate() == pytest.approx(5.0, rel=0.05)  # not the overall 12.5
    text = bar.text()
    assert "3,000/10,000 steps 30.0% | 5 steps/s | 4m00s elapsed | 23m" in text


def test_plain_lines_off_a_terminal_and_quiet():
    clock, out = Clock(), io.StringIO()
    bar = TrainProgress("e2e", 400, stream=out, clock=clock)
    assert not bar.tty
    for k in range(1, 5):
        clock.t += 10.0
        bar.update(k * 100 - 50)  # no output between logged rows
        bar.log(k * 100, f"SR 0.{k}0")
    bar.note("[e2e] a message")
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 5 and lines[-1] == "[e2e] a message"
    assert lines[0] == "[e2e] 100/400 steps 25.0% | 10 steps/s | 0m10s elapsed | 0m30s left | SR 0.10"
    assert all(LINE.match(ln) for ln in lines[:4]) and "100.0%" in lines[3] and "0m00s left" in lines[3]
    quiet = io.StringIO()
    q = TrainProgress("e2e", 400, stream=quiet, enabled=False, clock=clock)
    q.update(100)
    q.log(200, "x")
    q.note("y")
    q.close()
    assert quiet.getvalue() == ""
    sunk: list[str] = []
    s = TrainProgress("drl_vo", 400, stream=Tty(), sink=sunk.append, clock=clock)  # a sink: never a bar
    s.log(200, "SR 0.50")
    assert not s.tty and sunk == ["[drl_vo] 200/400 steps 50.0% | ? steps/s | 0m00s elapsed | ? left | SR 0.50"]


def test_one_redrawn_line_on_a_terminal(monkeypatch):
    import shutil

    monkeypatch.setattr(shutil, "get_terminal_size", lambda fallback=(100, 20): __import__("os").terminal_size(
        (200, 20)))
    clock, out = Clock(), Tty()
    bar = TrainProgress("drl_nsuo", 1000, stream=out, clock=clock)
    assert bar.tty
    clock.t += 1.0
    bar.update(100)
    bar.update(110)  # within 0.2 s: not redrawn
    bar.note("[drl_nsuo] step 110: curriculum switch")
    clock.t += 1.0
    bar.log(200, "SR 0.50")
    bar.close()
    text = out.getvalue()
    assert "\n" not in text.split("curriculum switch\n")[1].rstrip("\n")  # one line, redrawn in place
    draws = [d for d in text.split("\r") if d.startswith("[drl_nsuo] [")]
    assert len(draws) == 4  # update(100), the redraw after the note, log(200), close
    assert draws[0] == ("[drl_nsuo] [##......................] 100/1,000 steps 10.0% | 100 steps/s | "
                        "0m01s elapsed | 0m09s left\x1b[K")
    assert draws[-1].endswith("| SR 0.50\x1b[K\n")
    assert "\r\x1b[K[drl_nsuo] step 110: curriculum switch\n" in text
    # a terminal too narrow for the full bar: a shorter one, then none and the line cut (a wrapped
    # line cannot be redrawn in place)
    monkeypatch.setattr(shutil, "get_terminal_size", lambda fallback=(100, 20): __import__("os").terminal_size(
        (97, 20)))
    mid = Tty()
    TrainProgress("drl_nsuo", 1000, stream=mid, clock=clock).log(500, "SR 0.50")
    line = mid.getvalue().split("\r")[-1].replace("\x1b[K", "")
    assert len(line) == 96 and line.startswith("[drl_nsuo] [#######.......] 500/1,000 steps 50.0%")
    monkeypatch.setattr(shutil, "get_terminal_size", lambda fallback=(100, 20): __import__("os").terminal_size(
        (60, 20)))
    narrow = Tty()
    b2 = TrainProgress("drl_nsuo", 1000, stream=narrow, clock=clock)
    b2.log(500, "SR 0.50")
    line = narrow.getvalue().split("\r")[-1].replace("\x1b[K", "")
    assert len(line) == 59 and line.startswith("[drl_nsuo] 500/1,000 steps 50.0%")


def _e2e_lines():
    from test_e2e import _tiny, open_world

    from planners.e2e.train import train

    lines: list[str] = []
    train(_tiny(800), None, worlds=[open_world()], log=lines.append)
    return lines


def _drl_vo_lines():
    from test_drl_vo import _tiny, open_world

    from planners.drl_vo.train import train

    lines: list[str] = []
    train(_tiny(512, epochs=1), None, worlds=[open_world(0.0)], log=lines.append)
    return lines


def _sac_lines(capsys, out):
    from dataclasses import replace

    from test_drl_nsuo_train import _tiny

    from planners.drl_nsuo.train import train

    cfg = _tiny("ipaprec", steps=200)
    train(replace(cfg, sac=replace(cfg.sac, learning_starts=100)), out, quiet=False)
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("[")]


@pytest.mark.slow
def test_all_trainers_write_the_same_format(capsys, tmp_path):
    """e2e (TD3), drl_vo (PPO) and ipaprec (SAC, as drl_nsuo) off a terminal: one line format."""
    for name, lines in (("e2e", _e2e_lines()), ("drl_vo", _drl_vo_lines()), ("ipaprec", _sac_lines(capsys, tmp_path))):
        assert lines, name
        for ln in lines:
            m = LINE.match(ln)
            assert m and m.group(1) == name, ln
            assert m.group(8) and "SR " in m.group(8), ln
        last = LINE.match(lines[-1])
        assert last.group(2) == last.group(3) and last.group(7) == "0m00s", lines[-1]
