"""``unilegs-eval student`` (Table III) with its transfer rows: held-out family variants (``--held-out``), a robot on
a model file (``--model``), terrains at a difficulty (``--terrain --difficulty``); each row normalised by its robot's
teacher on the same variant and model. Bad input: one line, exit code 2, checked before any evaluation, nothing
written. Evaluations are cut to one command and 0.3 s episodes here (the table's code paths, not its numbers)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import unilegs.training.distill as distill_module
import unilegs.training.evaluate as evaluate_module
from tests.conftest import menagerie_available
from unilegs.robot import load_robot
from unilegs.training.cli import eval_main
from unilegs.training.distill import save_student
from unilegs.training.families import family_config, fingerprint, held_out_variants
from unilegs.training.students import make_student

ROOT = Path(__file__).resolve().parents[2]
TEACHERS = ROOT / "models" / "teachers"
A1, GO2 = TEACHERS / "a1" / "model_799.pt", TEACHERS / "go2" / "model_799.pt"
ONE_LEG = """<mujoco><worldbody><body name="trunk" pos="0 0 0.3"><freejoint/><geom type="box" size=".2 .1 .05"/>
<body name="leg"><joint name="knee" type="hinge"/><geom type="capsule" fromto="0 0 0 0 0 -.2" size=".02"/></body>
</body></worldbody></mujoco>"""
FAMILY = {"enabled": True, "count": 2, "held_out_count": 1}


@pytest.fixture
def calls(monkeypatch):
    """Short evaluations, and every ``evaluate_policy`` call (its description and keyword arguments) recorded."""
    seen: list[tuple] = []
    real_eval, real_config = evaluate_module.evaluate_policy, evaluate_module.eval_config

    def short_config(*args, **kwargs):
        cfg = real_config(*args, **kwargs)
        cfg["env"]["episode_length_s"] = 0.3
        return cfg

    def recording(desc, act_fn, **kwargs):
        seen.append((desc, kwargs))
        return real_eval(desc, act_fn, **kwargs)

    monkeypatch.setattr(evaluate_module, "DEFAULT_COMMANDS", ((0.5, 0.0, 0.0),))
    monkeypatch.setattr(evaluate_module, "eval_config", short_config)
    monkeypatch.setattr(evaluate_module, "evaluate_policy", recording)
    return seen


@pytest.fixture(scope="module")
def student(tmp_path_factory):
    path = tmp_path_factory.mktemp("students") / "mlp.pt"
    save_student(make_student("mlp", hidden=(16,)), path, ["a1"])
    return path


def a1_teacher_with_family(run: Path, family: str) -> Path:
    """The A1 teacher's weights under a config whose ``[family]`` table is ``family`` (TOML lines)."""
    run.mkdir(parents=True, exist_ok=True)
    shutil.copy(A1, run / A1.name)
    config = (A1.parent / "config.toml").read_text()
    assert "[family]" not in config  # trained before families
    (run / "config.toml").write_text(f"{config}\n[family]\n{family}\n")
    return run / A1.name


@pytest.fixture(scope="module")
def family_teacher(tmp_path_factory):
    """A config that says the A1 teacher trained on a family of two variants, one more held out."""
    return a1_teacher_with_family(tmp_path_factory.mktemp("a1-family"), "enabled = true\ncount = 2\nheld_out_count = 1")


def argv(tmp_path, student, out, *extra) -> list[str]:
    """Only the teachers a test names (an empty --teachers folder), so only their rows are evaluated."""
    empty = tmp_path / "no-teachers"
    empty.mkdir(exist_ok=True)
    return ["student", "--students", str(student), "--teachers", str(empty), "--out", str(out), *extra]


def test_mixed_terrain_at_a_difficulty(tmp_path, student, calls, capsys):
    out = tmp_path / "t3"
    rc = eval_main(argv(tmp_path, student, out, "--teacher", f"a1={A1}", "--terrain", "mixed", "--difficulty", "easy"))
    assert rc == 0, capsys.readouterr().err
    assert len(calls) == 2 and all(k["terrain"] == "mixed" and k["difficulty"] == "easy" for _, k in calls)
    table = json.loads(out.with_suffix(".json").read_text())
    assert list(table) == ["a1"] and table["a1"]["terrain"] == "mixed" and table["a1"]["difficulty"] == "easy"
    assert out.with_suffix(".md").read_text().startswith("Table III on mixed (easy):")
    assert out.with_suffix(".png").is_file()


def test_paper_reward_scores_teacher_and_student_alike(tmp_path, student, calls, capsys):
    out = tmp_path / "t3"
    assert eval_main(argv(tmp_path, student, out, "--teacher", f"a1={A1}", "--reward", "paper")) == 0
    assert len(calls) == 2 and all(k["reward"] == "paper" for _, k in calls)  # the teacher's and the student's
    assert json.loads(out.with_suffix(".json").read_text())["a1"]["reward"] == "paper"
    assert out.with_suffix(".md").read_text().startswith("Table III on flat, paper reward:")
    with pytest.raises(SystemExit) as bad:  # argparse's one line and exit code 2, before anything runs
        eval_main(argv(tmp_path, student, tmp_path / "t4", "--teacher", f"a1={A1}", "--reward", "style"))
    assert bad.value.code == 2 and "--reward" in capsys.readouterr().err and not (tmp_path / "t4.md").exists()


def test_held_out_rows_are_normalised_by_the_teacher_on_the_same_variant(
    tmp_path, student, family_teacher, calls, monkeypatch, capsys
):
    given = []
    real_act = distill_module.student_act_fn

    def recording_act(model, desc):
        given.append(desc)
        return real_act(model, desc)

    monkeypatch.setattr(distill_module, "student_act_fn", recording_act)
    out = tmp_path / "t3"
    assert eval_main(argv(tmp_path, student, out, "--teacher", f"a1={family_teacher}", "--held-out")) == 0  # every one
    variant = held_out_variants(load_robot("a1"), family_config(FAMILY))[0].desc
    table = json.loads(out.with_suffix(".json").read_text())
    assert list(table) == ["a1", "a1#held_out0"]
    row = table["a1#held_out0"]
    assert row["kind"] == "held_out" and row["variant"] == 0 and row["robot"] == "a1"
    assert row["mlp"] == pytest.approx(row["mlp_return"] / row["teacher_return"])
    for who in ("teacher", "mlp"):  # where each return comes from: per command, and they average to it
        cmds = row[f"{who}_per_command"]
        assert [c["command"] for c in cmds] == [[0.5, 0.0, 0.0]]
        assert cmds[0]["return"] == pytest.approx(row[f"{who}_return"]) and cmds[0]["fall"] in (0.0, 1.0)
    # the row's teacher and student both ran on the variant (the student with its descriptor), the a1 row on a1
    assert [fingerprint(d) for d, _ in calls[2:]] == [fingerprint(variant)] * 2
    assert fingerprint(given[-1]) == fingerprint(variant) and fingerprint(calls[0][0]) != fingerprint(variant)
    md = capsys.readouterr().out
    assert "| A1 held-out 0 | 1.0000 |" in md and "| *Average (held-out variants)* | 1.0000 |" in md


@pytest.mark.skipif(not menagerie_available(), reason="MENAGERIE_ROOT not set")
def test_menagerie_go2_row_is_normalised_by_the_go2_teacher_on_that_model(tmp_path, student, calls, capsys):
    out = tmp_path / "t3"
    assert eval_main(argv(tmp_path, student, out, "--teacher", f"go2={GO2}", "--model", "menagerie")) == 0
    table = json.loads(out.with_suffix(".json").read_text())
    assert list(table) == ["go2", "go2@menagerie"] and table["go2@menagerie"]["model"] == "menagerie"
    assert [k["model"] for _, k in calls] == ["builtin", "builtin", "menagerie", "menagerie"]  # teacher, student
    assert f"| Go2 (test), Menagerie model | 1.0000 | {table['go2@menagerie']['mlp']:.4f} ± " in capsys.readouterr().out


BAD = [
    (["--teacher", f"go2={GO2}", "--model", "{tmp}/none.xml"], "model file not found"),
    (["--teacher", f"go2={GO2}", "--model", "go2={tmp}/one_leg.xml"], "no hinge joint(s)"),  # not Go2's joints
    (["--model", "nosuch=menagerie"], "'nosuch' is not a robot of the table"),
    (["--model", "a1=menagerie"], "no [menagerie] table"),
    (["--model", "builtin"], "give menagerie or an MJCF file"),
    (["--held-out", "a1"], "did not train on a morphology family"),  # the committed A1 teacher: no [family]
    (["--held-out"], "no training robot's teacher trained on a morphology family"),  # bare: none has one
    (["--held-out", "hexapod"], "no teacher for hexapod"),
    (["--model", "anymal=menagerie"], "no teacher for anymal"),
    (["--teacher", "a1"], "give robot=checkpoint"),
    (["--teacher", "cat=x.pt"], "'cat' is not a robot of the table"),
    (["--teacher", f"a1={GO2}"], "was trained for 'go2', not 'a1'"),
    (["--teacher", "a1={tmp}/missing.pt"], "teacher checkpoint not found"),
    (["--teacher", "a1={tmp}/junk.pt"], "not a readable teacher checkpoint"),
    (["--teacher", "a1={tmp}/mlp.pt"], "is not a teacher checkpoint"),  # a student
    (["--episodes", "0"], "--episodes must be >= 1"),
]


@pytest.mark.parametrize(("extra", "says"), BAD, ids=[b[1] for b in BAD])
def test_bad_input_is_one_line_before_any_evaluation_and_writes_nothing(tmp_path, student, calls, capsys, extra, says):
    out = tmp_path / "out" / "t3"
    (tmp_path / "one_leg.xml").write_text(ONE_LEG)
    (tmp_path / "junk.pt").write_bytes(b"junk")
    shutil.copy(student, tmp_path / "mlp.pt")
    extra = [x.replace("{tmp}", str(tmp_path)) for x in extra]
    assert eval_main(argv(tmp_path, student, out, "--teacher", f"a1={A1}", *extra)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("unilegs-eval: ") and says in err, err
    assert not calls and not out.parent.exists()


@pytest.mark.parametrize("extra", [["--held-out", "go2"], ["--terrain", "lava"], ["--difficulty", "brutal"]])
def test_bad_choices_are_one_line_from_the_parser(tmp_path, student, capsys, extra):
    out = tmp_path / "t3"
    with pytest.raises(SystemExit) as e:
        eval_main(argv(tmp_path, student, out, *extra))
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and "invalid choice" in err
    assert not out.with_suffix(".json").exists()


@pytest.mark.parametrize(
    ("family", "says"),
    [
        ("enabled = true\nheld_out_count = 0", "held_out_count = 0 in "),
        ("enabled = true\nheld_out = 3", "[family]: unknown key 'held_out'"),
        ("enabled = false", "did not train on a morphology family"),
    ],
)
def test_held_out_needs_a_family_with_held_out_variants(tmp_path, student, calls, capsys, family, says):
    teacher = a1_teacher_with_family(tmp_path / "a1", family)
    out = tmp_path / "out" / "t3"
    assert eval_main(argv(tmp_path, student, out, "--teacher", f"a1={teacher}", "--held-out", "a1")) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and says in err and str(teacher.parent / "config.toml") in err, err
    assert not calls and not out.parent.exists()


def _paired_episodes(rng, commands=4, episodes=16):
    """A teacher's and two students' returns on the same episodes: a per-command level, a per-episode start effect
    shared by all three (the paired part), each policy's own noise. Student a's ratio to the teacher differs by
    command (so an unstratified error is too big); b is a uniformly 30 % worse copy of a (so the teacher's noise in
    the denominator matters for the difference)."""
    level = np.repeat(10.0 + 3.0 * np.arange(commands), episodes)
    ratio = np.repeat(np.linspace(0.6, 1.2, commands), episodes)
    start = rng.normal(0.0, 2.0, level.size)
    t = level + start + rng.normal(0.0, 0.5, level.size)
    a = ratio * (level + start) + rng.normal(0.0, 1.0, level.size)
    b = 0.7 * a + rng.normal(0.0, 0.3, level.size)
    return t, a, b


def test_standard_errors_match_the_spread_of_repeated_tables():
    """ratio_se and difference_se against the spread of the same estimate over many independent tables."""
    from unilegs.training.distill import difference_se, ratio_se

    rng = np.random.default_rng(0)
    ratios, diffs, ses, dses = [], [], [], []
    for _ in range(3000):
        t, a, b = _paired_episodes(rng)
        ratios.append(a.mean() / t.mean())
        diffs.append((a.mean() - b.mean()) / t.mean())
        ses.append(ratio_se(a.tolist(), t.tolist(), 16))
        row = {"episodes": 16, "teacher_episode_returns": t, "a_episode_returns": a, "b_episode_returns": b}
        dses.append(difference_se(row, "a", "b"))
    assert np.mean(ses) == pytest.approx(np.std(ratios), rel=0.08)
    assert np.mean(dses) == pytest.approx(np.std(diffs), rel=0.08)
    assert math.isnan(ratio_se([1.0, 2.0], [1.0, 2.0], 1))  # one episode a command: no within-command spread
    assert math.isnan(difference_se({"episodes": 2, "a": 1.0}, "a", "b"))  # a table without episode returns


def _row(rng, gap: float) -> dict:
    """A table row of two students on 2 commands x 8 episodes; mlp is ``gap`` of the teacher's return below."""
    from unilegs.training.distill import ratio_se

    t, a, _ = _paired_episodes(rng, 2, 8)
    b = a - gap * t.mean() + rng.normal(0.0, 0.01, a.size)
    row = {"episodes": 8, "teacher_episode_returns": t.tolist()}
    for name, s in (("transformer", a), ("mlp", b)):
        row |= {name: s.mean() / t.mean(), f"{name}_se": ratio_se(s.tolist(), t.tolist(), 8)}
        row[f"{name}_episode_returns"] = s.tolist()
    return row


def test_table_shows_standard_errors_and_stars_a_clear_difference():
    from unilegs.training.distill import format_table

    rng = np.random.default_rng(1)
    table = {"a1": _row(rng, 0.0), "aliengo": _row(rng, 0.2)}
    md = format_table(table, ["transformer", "mlp"])
    lines = {ln.split("|")[1].strip(): ln for ln in md.splitlines()}
    assert "±" in lines["A1"] and not lines["A1"].rstrip(" |").endswith("*")
    assert lines["Aliengo"].rstrip(" |").endswith("*")
    assert "| transformer - mlp |" in md.splitlines()[0]
    # the average: the mean of the rows, its error sqrt(sum se^2) / k
    se = np.hypot(table["a1"]["transformer_se"], table["aliengo"]["transformer_se"]) / 2
    mean = (table["a1"]["transformer"] + table["aliengo"]["transformer"]) / 2
    assert f"| {mean:.4f} ± {se:.4f} |" in lines["*Average (training)*"]
    # one student: no difference column
    assert "-" not in format_table(table, ["mlp"]).splitlines()[0].replace("|---", "")
