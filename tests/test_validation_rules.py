"""Every validation rule of docs/validation.md, one case each, by its id.

``RULES`` maps each rule id to a case that breaks that rule alone; a test
checks that the ids here and the ids in docs/validation.md are the same list,
so a rule cannot be promised without a test, nor tested without being
documented.  Study-file cases are also run through the command line: one
line on stderr, exit status 2, nothing written.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spart_uq import simulate
from spart_uq.studies import StudyError, load_study, parse_study
from spart_uq.studies.run import check_study
from spart_uq.terminal import main

DOC = Path(__file__).resolve().parent.parent / "docs" / "validation.md"
#: the exact message of each rule's case, stored (tests/golden/README.md)
MESSAGES = Path(__file__).resolve().parent / "golden" / "validation_messages.json"

BASE = """
[study]
name = "v"
method = "sobol"
seed = 1
outputs = ["L_tot"]

[model]
spin = "constant"

[gain]
twin_drag = "poncelet"

[scenario]
row = 2

[sobol]
N = 64

[inputs.F0]
dist = "uniform"
low = 22000.0
high = 33000.0
"""
F0 = 'dist = "uniform"\nlow = 22000.0\nhigh = 33000.0'
MC = [('method = "sobol"', 'method = "montecarlo"'), ("[sobol]\nN = 64", "[montecarlo]\nN = 64")]
MORRIS = [('method = "sobol"', 'method = "morris"'), ("[sobol]\nN = 64", "[morris]")]
TABLE1 = [('method = "sobol"', 'method = "table1"'), ("[sobol]\nN = 64", ""),
          ('outputs = ["L_tot"]', "")]
B_INPUT = '\n[inputs.B]\ndist = "uniform"\nlow = 8.87\nhigh = 13.30\n'
DEP = "\n[dependence]\nspearman = {{ {} }}\n"
_EVENT = '[events.short]\noutput = "L_tot"\nmax = 115.0\n\n'


def _method(name, outputs, section):
    return [('method = "sobol"', f'method = "{name}"'),
            ('outputs = ["L_tot"]', f"outputs = {outputs}"), ("[sobol]\nN = 64", section)]


#: a valid reliability and design study, each edited below to break one rule
_RELIABILITY = _method("reliability", '["L_tot", "short"]',
                       _EVENT + '[reliability]\nevent = "short"\nmax_runs = 10000')
_DESIGN = _method("design", '["L_tot", "reach"]',
                  '[events.reach]\noutput = "L_tot"\nmin = 150.0\n\n[design]\n'
                  'variable = "M_ch"\nvalues = [20.0, 30.0]\nevent = "reach"\ntarget = 0.9\n'
                  'N = 1000')


def _edited(edits, old, new):
    """``edits`` with ``old`` replaced by ``new`` in the text they put in."""
    return [(a, b.replace(old, new)) for a, b in edits]


def study(edits=(), append="", words=()):
    """A study-file case: replacements on BASE, text appended, words of the message."""
    return ("study", list(edits), append, list(words))


def sim(call, exc, words):
    """A simulate case: ``call()`` raises ``exc`` with ``words`` in its message."""
    return ("simulate", call, exc, list(words))


#: A calibration study and its data file (the calibration cases need both on disk).
CAL_BASE = """
[study]
name = "c"
method = "calibration"
seed = 1
outputs = ["L_tot"]

[data]
file = "tests.csv"
sigma_L_tot = 1.0

[calibration]
max_steps = 10

[inputs.F0]
dist = "uniform"
low = 20000.0
high = 34000.0
"""
CAL_CSV = "M0,V_ent,L_tot\n300,300,50\n450,320,160\n"
CAL_B = '\n[inputs.B]\ndist = "uniform"\nlow = 8.0\nhigh = 14.0\n'
T_PS = [('outputs = ["L_tot"]', 'outputs = ["L_tot", "T_ps"]'),
        ("sigma_L_tot = 1.0", "sigma_L_tot = 1.0\nsigma_T_ps = 0.1")]


def calib(edits=(), append="", csv=CAL_CSV, words=()):
    """A calibration case: replacements on CAL_BASE, text appended, the data file's
    text, words of the message."""
    return ("calib", list(edits), append, csv, list(words))


#: rule id (docs/validation.md) -> a case that breaks that rule
RULES = {
    "FILE-READ": ("special",),
    "FILE-TOML": study([("N = 64", "N = = 64")], "", ["not valid TOML", "line"]),
    "SECTION-UNKNOWN": study([], "[bogus]\nx = 1\n", ["bogus", "unknown section"]),
    "SECTION-TABLE": study([("\n[study]", "run = 5\n[study]")], "",
                           ["run: must be a table [run]"]),
    "KEY-UNKNOWN": study([("N = 64", "N = 64\nsamples = 3")], "", ["sobol.samples", "unknown key"]),
    "STUDY-METHOD": study([('method = "sobol"', 'method = "fast"')], "",
                          ["study.method", "sobol", "'fast'"]),
    "STUDY-MODEL": study([('seed = 1', 'seed = 1\nmodel = "borehole"')], "",
                         ["study.model", "ishigami"]),
    "STUDY-NAME": study([('name = "v"', 'name = "a/b"')], "", ["study.name", "letters"]),
    "STUDY-SEED": study([("seed = 1", "seed = -1")], "", ["study.seed", ">= 0"]),
    "OUTPUTS-LIST": study([('outputs = ["L_tot"]', 'outputs = "L_tot"')], "",
                          ["study.outputs", "list of names"]),
    "OUTPUTS-KNOWN": study([('outputs = ["L_tot"]', 'outputs = ["depth"]')], "",
                           ["study.outputs", "depth"]),
    "OUTPUTS-NONEMPTY": study([('outputs = ["L_tot"]', "outputs = []")], "",
                              ["study.outputs", "at least one"]),
    "ISHIGAMI-ALONE": study([('seed = 1', 'seed = 1\nmodel = "ishigami"'),
                             ('outputs = ["L_tot"]', 'outputs = ["Y"]'),
                             ("[inputs.F0]", "[inputs.x1]"), ('[gain]\ntwin_drag = "poncelet"', "")],
                            "", ["study.model", "ishigami", "[scenario]"]),
    "MODEL-CHOICE": study([('spin = "constant"', 'spin = "fast"')], "", ["model.spin", "dynamic"]),
    "MODEL-GRAVITY": study([('spin = "constant"', 'spin = "constant"\ngravity = 1')], "",
                           ["model.gravity", "true or false"]),
    "MODEL-VOPT": study([('spin = "constant"', 'spin = "constant"\nv_opt = -3.0')], "",
                        ["model.v_opt", "> 0"]),
    "GAIN-TWIN": study([('twin_drag = "poncelet"', 'twin_drag = "none"')], "",
                       ["gain.twin_drag", "same_law"]),
    "GAIN-SPINUP": study([('twin_drag = "poncelet"', 'spinup_speed_loss = 1.0')], "",
                         ["gain.spinup_speed_loss", "[0, 1)"]),
    "FIXED-KNOWN": study([], "[fixed]\ndepth = 3.0\n", ["fixed.depth", "unknown input"]),
    "FIXED-NUMBER": study([], '[fixed]\nB = "11"\n', ["fixed.B", "must be a number"]),
    "FIXED-RANGE": study([], "[fixed]\nbeta_deg = 95.0\n", ["fixed.beta_deg", "(0, 90)", "95"]),
    "INPUT-KNOWN": study([("[inputs.F0]", "[inputs.F_0]")], "", ["inputs.F_0", "unknown input"]),
    "INPUT-NOT-FIXED": study([], "[fixed]\nF0 = 27000.0\n", ["inputs.F0", "also given in [fixed]"]),
    "INPUT-SOME": study([("[inputs.F0]\n" + F0, "")], "", ["inputs", "at least one"]),
    "INPUT-TABLE1-NONE": study(TABLE1, "", ["inputs", "table1", "deterministic"]),
    "DIST-TABLE": study([("[inputs.F0]\n" + F0, "[inputs]\nF0 = 3.0")], "",
                        ["inputs.F0", "must be a table"]),
    "DIST-KNOWN": study([('dist = "uniform"', 'dist = "gamma"')], "", ["inputs.F0.dist", "gamma"]),
    "DIST-PARAM-UNKNOWN": study([("high = 33000.0", "high = 33000.0\nshape = 2.0")], "",
                                ["inputs.F0.shape", "unknown key"]),
    "DIST-PARAM-MISSING": study([("high = 33000.0", "")], "", ["inputs.F0.high", "missing"]),
    "DIST-PARAM-NUMBER": study([("high = 33000.0", 'high = "33000"')], "",
                               ["inputs.F0.high", "finite number"]),
    "DIST-LOW-HIGH": study([("low = 22000.0", "low = 33000.0")], "", ["inputs.F0", "low", "high"]),
    "DIST-MODE": study([(F0, 'dist = "triangular"\nlow = 22000.0\nmode = 40000.0\nhigh = 33000.0')],
                       "", ["inputs.F0.mode", "[low, high]"]),
    "DIST-SCALE": study([(F0, 'dist = "lognormal"\nmu = 10.0\nsigma = 0.0')], "",
                        ["inputs.F0.sigma", "> 0"]),
    "DIST-SUPPORT": study([(F0, 'dist = "normal"\nmean = 27514.68\nsd = 5000.0')], "",
                          ["inputs.F0", "normal", "outside the range"]),
    "MORRIS-BOUNDED": study([*MORRIS, (F0, 'dist = "normal"\nmean = 27514.68\nsd = 5000.0')], "",
                            ["inputs.F0", "morris", "bounded"]),
    "GAS-INPUTS-ACT": study([], '[inputs.nu]\ndist = "uniform"\nlow = 0.5\nhigh = 0.67\n',
                            ["inputs.nu", "thrust loss", "no spin-gain output"]),
    "SCENARIO-ROW-OR-ROWS": study([("row = 2", "row = 2\nrows = [2]")], "",
                                  ["scenario", "not both"]),
    "SCENARIO-ROWS-LIST": study(MC + [("row = 2", "rows = 2")], "",
                                ["scenario.rows", "list of Table 1 row numbers"]),
    "SCENARIO-ROW-KNOWN": study([("row = 2", "row = 7")], "", ["scenario.row:", "7", "1-6"]),
    "SCENARIO-ONE": study([("row = 2", "rows = [2, 3]")], "", ["scenario.rows", "one scenario"]),
    "SCENARIO-NUMBER": study([("row = 2", 'V_ent = "fast"')], "", ["scenario.V_ent", "number"]),
    "SCENARIO-RANGE": study([("row = 2", "M0 = -5.0\nM_ch = 1.0\nV_ent = 280.0")], "",
                            ["scenario.M0", "(0, inf)"]),
    "SCENARIO-NOT-UNCERTAIN": study(
        [("row = 2", "V_ent = 280.0")], '[inputs.V_ent]\ndist = "uniform"\nlow = 260.0\nhigh = 300.0\n',
        ["scenario.V_ent", "also an uncertain input"]),
    "MASSES": study([("row = 2", "M0 = 100.0\nM_ch = 150.0")], "", ["scenario", "M_ch", "M0"]),
    "METHOD-SECTION": study([("[sobol]", "[montecarlo]")], "", ["montecarlo", "sobol"]),
    "SETTING-INT": study([("N = 64", 'N = "64"')], "", ["sobol.N", "integer"]),
    "SETTING-BOOL": study([("N = 64", 'N = 64\nsecond_order = "yes"')], "",
                          ["sobol.second_order", "true or false"]),
    "SETTING-LEVEL": study([("N = 64", "N = 64\nconf_level = 1.5")], "",
                           ["sobol.conf_level", "(0, 1)"]),
    "SETTING-SAMPLING": study(MC + [("N = 64", 'N = 64\nsampling = "sobol"')], "",
                              ["montecarlo.sampling", "lhs"]),
    "SOBOL-N": study([("N = 64", "N = 48")], "", ["sobol.N", "power of two"]),
    "MORRIS-LEVELS": study(MORRIS + [("[morris]", "[morris]\nlevels = 3")], "",
                           ["morris.levels", "even"]),
    "MORRIS-TRAJECTORIES": study(MORRIS + [("[morris]", "[morris]\ntrajectories = 1")], "",
                                 ["morris.trajectories", ">= 2"]),
    "RUN-CHUNK-ROWS": study([], "[run]\nchunk_rows = 0\n", ["run.chunk_rows", ">= 1"]),
    "VARIANTS-ARRAY": study([("\n[study]", "variants = 3\n[study]")], "",
                            ["variants", "array of tables"]),
    "VARIANT-NAME": study([], '[[variants]]\nname = ""\n', ["variants[0].name", "letters"]),
    "VARIANT-NAME-UNIQUE": study([], '[[variants]]\nname = "base"\n',
                                 ["variants[0].name", "used twice"]),
    "EVENT-KNOWN": study(_edited(_RELIABILITY, 'event = "short"', 'event = "long"'), "",
                         ["reliability.event", "'long'", "events: short"]),
    "EVENT-OUTPUT": study(_edited(_RELIABILITY, 'output = "L_tot"', 'output = "G"'), "",
                          ["events.short.output", "'G'", "need one of them"]),
    "EVENT-BOUNDS": study(_edited(_RELIABILITY, "max = 115.0", "max = 115.0\nmin = 200.0"), "",
                          ["events.short", "min must be <= max"]),
    "EVENT-BOUND-GIVEN": study(_edited(_RELIABILITY, "max = 115.0\n", ""), "",
                               ["events.short", "give min and/or max"]),
    "RELIABILITY-MAX-RUNS": study(_edited(_RELIABILITY, "max_runs = 10000", "max_runs = 10"), "",
                                  ["reliability.max_runs", ">= 1000"]),
    "DESIGN-TARGET": study(_edited(_DESIGN, "target = 0.9", "target = 1.5"), "",
                           ["design.target", "(0, 1)"]),
    "DESIGN-VALUES-DISTINCT": study(_edited(_DESIGN, "[20.0, 30.0]", "[20.0, 20.0]"), "",
                                    ["design.values", "distinct"]),
    "DESIGN-VALUES-RANGE": study(_edited(_DESIGN, "[20.0, 30.0]",
                                         "{ low = 30.0, high = 20.0, n = 5 }"), "",
                                 ["design.values", "low must be < high"]),
    "DESIGN-VARIABLE-FREE": study(_DESIGN, "[fixed]\nM_ch = 25.0\n",
                                  ["design.variable", "[fixed]"]),
    "DESIGN-VALUE-VALID": study(_edited(_DESIGN, "[20.0, 30.0]", "[20.0, 900.0]"), "",
                                ["design.values", "M_ch = 900", "below M0"]),
    "DEPENDENCE-INPUT": study(MC, B_INPUT + DEP.format('"F0,mu0" = 0.5'),
                              ['dependence.spearman."F0,mu0"', "'mu0' is not an uncertain"]),
    "DEPENDENCE-RANGE": study(MC, B_INPUT + DEP.format('"F0,B" = 1.5'),
                              ["[-1, 1]", "got 1.5"]),
    "DEPENDENCE-NOT-ONE": study(MC, B_INPUT + DEP.format('"F0,B" = 1.0'),
                                ["F0,B = 1", "a function of the other"]),
    "DEPENDENCE-PAIR-ONCE": study(MC, B_INPUT + DEP.format('"F0,B" = 0.5, "B,F0" = 0.4'),
                                  ['"B,F0"', "given twice"]),
    "DEPENDENCE-CONSISTENT": study(
        MC, B_INPUT + '\n[inputs.b]\ndist = "uniform"\nlow = 0.1\nhigh = 0.3\n'
        + DEP.format('"F0,B" = 0.9, "F0,b" = 0.9, "B,b" = -0.9'),
        ["F0, B, b", "not consistent", "positive definite"]),
    "DEPENDENCE-METHOD": study(MORRIS, B_INPUT + DEP.format('"F0,B" = 0.5'),
                               ["method 'morris' does not take dependent inputs"]),
    "CALIB-DATA-FILE": calib([('file = "tests.csv"', 'file = "missing.csv"')], words=[
        "data.file", "cannot read", "missing.csv"]),
    "CALIB-DATA-ROWS": calib(csv="M0,V_ent,L_tot\n", words=["data.file", "no data rows"]),
    "CALIB-DATA-COLUMN": calib(csv="M0,V_ent,colour,L_tot\n300,300,1,50\n", words=[
        "data.file", "column 'colour' is neither an input of simulate nor an observed output"]),
    "CALIB-DATA-NUMBER": calib(csv="M0,V_ent,L_tot\n300,300,50\n310,300,abc\n", words=[
        "row 2, column L_tot: 'abc' is not a number"]),
    "CALIB-DATA-OBSERVED": calib(T_PS, csv="M0,V_ent,L_tot,T_ps\n300,300,50,1.0\n310,300,,\n",
                                 words=["data: test 2 has no observation of L_tot, T_ps"]),
    "CALIB-SIGMA": calib([("sigma_L_tot = 1.0", "sigma_L_tot = -1.0")], words=[
        "data.sigma_L_tot: test 1: a measurement error must be a number > 0"]),
    "CALIB-OUTPUT": calib([('outputs = ["L_tot"]', 'outputs = ["L_twin"]'),
                           ("sigma_L_tot = 1.0", "")],
                          words=["study.outputs: 'L_twin' cannot be observed", "G"]),
    "CALIB-DATA-RANGE": calib(csv="M0,V_ent,L_tot\n300,-5,50\n", words=["data.V_ent: test 1"]),
    "CALIB-WALKERS": calib([("max_steps = 10", "max_steps = 10\nwalkers = 3")], CAL_B, words=[
        "calibration.walkers: must be >= 2 x the 2 parameters = 4"]),
    "CALIB-WALKERS-INDEPENDENCE": calib([("max_steps = 10", "max_steps = 10\nwalkers = 6")], CAL_B,
                                        words=["calibration.walkers: moves = 'independence' "
                                               "needs >= 2 x (the 2 parameters + 2) = 8"]),
    "CALIB-MOVES": calib([("max_steps = 10", 'max_steps = 10\nmoves = "walk"')], words=[
        "calibration.moves: must be one of independence, de, de-snooker, stretch, kde; "
        "got 'walk'"]),
    "TRIAL-RUN": ("special",),
    "CLI-EXIT-2": ("special",),
    "SIM-INPUT-KNOWN": sim(lambda: simulate({"depth": 3.0}), ValueError, ["depth", "allowed"]),
    "SIM-INPUT-NUMBER": sim(lambda: simulate({"V_ent": "280"}), TypeError, ["V_ent", "numeric"]),
    "SIM-INPUT-SHAPE": sim(lambda: simulate({"V_ent": [260.0, 280.0], "M0": [500.0, 510.0, 520.0]}),
                           ValueError, ["broadcast"]),
    "SIM-INPUT-RANGE": sim(lambda: simulate({"B": -1.0}), ValueError, ["'B'", "finite and in"]),
    "SIM-MASSES": sim(lambda: simulate({"M0": 100.0, "M_ch": 100.0}), ValueError,
                      ["'M_ch'", "< M0"]),
    "SIM-OPTIONS": sim(lambda: simulate({}, spin="fast"), ValueError, ["'spin'", "fast"]),
    "SIM-INPUTS-TYPE": sim(lambda: simulate([280.0]), TypeError, ["'inputs'", "mapping"]),
    "SIM-SERIES-INDEX": sim(lambda: simulate({"V_ent": pd.Series([260.0, 280.0], index=[0, 1]),
                                              "M0": pd.Series([500.0, 510.0], index=[1, 2])}),
                            ValueError, ["'V_ent'", "'M0'", "different indexes"]),
    "SIM-INERTIA": sim(lambda: simulate({"a": 0.0}, spin="routh"), ValueError,
                       ["routh", "moment of inertia"]),
    "SIM-DYNAMIC-MU0": sim(lambda: simulate({"mu0": 0.0, "I": 5.0}, spin="dynamic"), ValueError,
                           ["dynamic", "'mu0' > 0"]),
    "SIM-R-CONSTANT-THRUST": sim(lambda: simulate({"R": 0.0}, engine="constant_thrust"),
                                 ValueError, ["'R'", "constant_thrust"]),
    "SIM-R-BELOW-VOPT": sim(lambda: simulate({"V_ent": 10.0, "R": 0.0}), ValueError,
                            ["'R'", "below V_opt"]),
}
STUDY_RULES = [r for r, case in RULES.items() if case[0] == "study"]
CALIB_RULES = [r for r, case in RULES.items() if case[0] == "calib"]
SIM_RULES = [r for r, case in RULES.items() if case[0] == "simulate"]


def documented_rules():
    """The ids of docs/validation.md, in its order: lines '- `ID`: ...'."""
    return re.findall(r"^- `([A-Z0-9-]+)`:", DOC.read_text(encoding="utf-8"), re.MULTILINE)


def test_the_documented_rules_and_the_tested_rules_are_the_same_list():
    documented = documented_rules()
    assert len(documented) == len(set(documented)), "an id is used twice in docs/validation.md"
    assert documented == list(RULES), (
        f"documented but not tested: {sorted(set(documented) - set(RULES))}; "
        f"tested but not documented: {sorted(set(RULES) - set(documented))}; "
        "or the order differs")


def bad_text(rule):
    _, edits, appended, _ = RULES[rule]
    text = BASE
    for old, new in edits:
        assert text.count(old) == 1, (rule, old)
        text = text.replace(old, new)
    return text + appended


def test_the_base_study_is_valid():
    parse_study(BASE, path="ok.toml")


@pytest.mark.parametrize("rule", STUDY_RULES)
def test_study_rule(rule):
    """The message is one line: 'FILE: key: what is allowed'."""
    with pytest.raises(StudyError) as info:
        parse_study(bad_text(rule), path="studies/bad.toml")
    msg = str(info.value)
    assert msg.startswith("studies/bad.toml: ") and "\n" not in msg, msg
    for word in RULES[rule][3]:
        assert word in msg, f"{rule}: {word!r} not in {msg!r}"


@pytest.mark.parametrize("rule", SIM_RULES)
def test_simulate_rule(rule):
    _, call, exc, words = RULES[rule]
    with pytest.raises(exc) as info:
        call()
    for word in words:
        assert word in str(info.value), f"{rule}: {word!r} not in {info.value}"


def _lists_cut(msg):
    """The message with the lists that grow as methods are registered
    (studies/methods/) cut out: the sections, a section's keys and the methods.
    Every other list (distributions, inputs, spin laws...) is compared."""
    msg = re.sub(r"(unknown (?:section|key); allowed: )[^;]*", r"\1...", msg)
    return re.sub(r"(study\.method: must be one of )[^;]*", r"\1...", msg)


def messages():
    """{rule id: the message its case raises, lists cut}, for the stored file."""
    out = {}
    for rule in STUDY_RULES:
        try:
            parse_study(bad_text(rule), path="studies/bad.toml")
        except StudyError as e:
            out[rule] = _lists_cut(str(e))
    for rule in SIM_RULES:
        try:
            RULES[rule][1]()
        except (ValueError, TypeError) as e:
            out[rule] = _lists_cut(f"{type(e).__name__}: {e}")
    return out


def test_every_message_is_the_stored_one():
    """The whole text a user reads, not only its key words: a rephrased message
    regenerates the file (python tests/golden/regenerate.py messages)."""
    stored = json.loads(MESSAGES.read_text(encoding="utf-8"))
    fresh = messages()
    assert sorted(fresh) == sorted(stored)
    for rule in fresh:
        assert fresh[rule] == stored[rule], rule


def test_rule_FILE_READ(tmp_path):
    with pytest.raises(StudyError, match=re.escape(str(tmp_path / "missing.toml")) + ".*cannot read"):
        load_study(tmp_path / "missing.toml")


def test_rule_TRIAL_RUN(tmp_path):
    """R = 0 is valid alone, but row 6 enters at 0 m/s and must climb to V_opt."""
    path = tmp_path / "r0.toml"
    path.write_text(bad_text("SOBOL-N").replace("N = 48", "N = 16")
                    .replace("row = 2", "row = 6") + "[fixed]\nR = 0.0\n", encoding="utf-8")
    load_study(path)   # the file alone is valid
    with pytest.raises(StudyError) as info:
        check_study(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: a trial run of variant 'base' (Table 1 row 6) fails"), msg
    assert "'R' must be > 0" in msg and "\n" not in msg


@pytest.mark.parametrize("command", ["check", "run"])
def test_rule_CLI_EXIT_2(tmp_path, capsys, command):
    """Every study-file rule through the command line: one line, status 2, nothing written."""
    for rule in STUDY_RULES:
        path = tmp_path / f"{rule}.toml"
        path.write_text(bad_text(rule), encoding="utf-8")
        out = tmp_path / f"out-{rule}"
        args = [command, str(path)] + (["--out", str(out), "--quiet"] if command == "run" else [])
        assert main(args) == 2, rule
        err = capsys.readouterr().err
        assert err.startswith(f"spart-uq: error: {path}: ") and err.count("\n") == 1, (rule, err)
        assert not out.exists(), rule
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{r}.toml" for r in STUDY_RULES)


def test_every_study_rule_breaks_only_its_own_rule():
    """Each case differs from the valid BASE; the ids name distinct messages, so a
    case that trips an earlier rule by accident is seen by its words above."""
    texts = {rule: bad_text(rule) for rule in STUDY_RULES}
    assert all(t != BASE for t in texts.values())
    assert np.unique(list(texts.values())).size == len(texts)


def calib_files(rule, folder):
    """The study file and data file of a calibration case, written in ``folder``."""
    _, edits, appended, csv, _ = RULES[rule]
    text = CAL_BASE
    for old, new in edits:
        assert text.count(old) == 1, (rule, old)
        text = text.replace(old, new)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "tests.csv").write_text(csv, encoding="utf-8")
    path = folder / "cal.toml"
    path.write_text(text + appended, encoding="utf-8")
    return path


def test_the_calibration_base_is_valid(tmp_path):
    path = tmp_path / "cal.toml"
    (tmp_path / "tests.csv").write_text(CAL_CSV, encoding="utf-8")
    path.write_text(CAL_BASE, encoding="utf-8")
    load_study(path)


@pytest.mark.parametrize("rule", CALIB_RULES)
def test_calibration_rule(rule, tmp_path, capsys):
    """One line naming the file and the field, from the parser and the command line
    (exit status 2, nothing written)."""
    path = calib_files(rule, tmp_path / "s")
    with pytest.raises(StudyError) as info:
        load_study(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg, msg
    for word in RULES[rule][4]:
        assert word in msg, f"{rule}: {word!r} not in {msg!r}"
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == f"spart-uq: error: {msg}\n", err
    assert not out.exists()
