"""Pinned behaviour of spart_uq.studies.config: what a study file parses to, and every message.

``tests/test_validation_rules.py`` breaks each documented rule once and checks the
words of its message; a consistent change elsewhere (a default changed, a variant's
gain not merged, a fingerprint field dropped) passes it.  Here each shipped study is
parsed to a full dump (every field of the Study, its run_spec, fingerprint and
canonical form) compared with ``tests/golden/config_studies.json``, and the parser's
messages are compared whole (docs/mutation.md, target ``config``).

Regenerate the golden file, only for a deliberate change of the parser, with
``python tests/test_config_pins.py``; say in the commit why it moved.
"""
from __future__ import annotations

import json
import os
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from spart_uq.studies import StudyError, config, load_study, parse_study
from spart_uq.studies.config import canonical

REPO = Path(__file__).resolve().parent.parent
GOLDEN = REPO / "tests" / "golden" / "config_studies.json"
#: the shipped studies that parse alone (design_mch_calibrated needs a calibration's output)
SHIPPED = sorted(p.name for p in (REPO / "studies").glob("*.toml")
                 if p.name != "design_mch_calibrated.toml")


def dump(s):
    """Every field of a Study as JSON data, with its run_spec, fingerprint and canonical form."""
    def plain(x):
        return json.loads(json.dumps(
            x, default=lambda o: o.tolist() if isinstance(o, np.ndarray) else repr(o)))
    return plain({
        "name": s.name, "method": s.method, "seed": s.seed, "description": s.description,
        "outputs": s.outputs, "model": s.model, "gain": s.gain, "scenarios": s.scenarios,
        "fixed": s.fixed,
        "inputs": {k: [d.name, [float(v) for v in d.params], d.describe()]
                   for k, d in s.inputs.items()},
        "settings": s.settings, "chunk_rows": s.chunk_rows, "variants": s.variants,
        "test_model": s.test_model, "events": {k: e.spec() for k, e in s.events.items()},
        "dependence": None if s.dependence is None else np.asarray(s.dependence.spearman),
        "groups": s.groups, "run_spec": s.run_spec(), "fingerprint": s.fingerprint(),
        "canonical": canonical(s)})


#: small inline studies that reach the defaults and the paths no shipped study takes
INLINE = {
    "minimal": '[study]\nmethod = "montecarlo"\n[inputs.F0]\ndist = "uniform"\n'
               'low = 22000.0\nhigh = 33000.0\n',
    "table1_default_rows": '[study]\nmethod = "table1"\n',
    "uncertain_mass_in_row": '[study]\nmethod = "montecarlo"\noutputs = ["L_tot"]\n'
                             '[scenario]\nrow = 3\n[inputs.M_ch]\ndist = "uniform"\n'
                             'low = 10.0\nhigh = 30.0\n',
    "variants_merge": '[study]\nmethod = "sobol"\nseed = 4\noutputs = ["G"]\n'
                      '[model]\nspin = "routh"\nengine = "constant_thrust"\nv_opt = 0.5\n'
                      'gravity = false\n'
                      '[gain]\ntwin_drag = "same_law"\nthrust_loss = true\n'
                      'spinup_speed_loss = 0.0\n[scenario]\nrow = 2\n[sobol]\nN = 64\n'
                      '[inputs.k_gas]\ndist = "uniform"\nlow = 1.2\nhigh = 1.3\n'
                      '[[variants]]\nname = "a"\nmodel = {spin = "none"}\n'
                      '[[variants]]\nname = "b"\ngain = {thrust_loss = false}\n'
                      '[run]\nchunk_rows = 100\n',
    "groups": '[study]\nmethod = "sobol"\noutputs = ["L_tot"]\n[sobol]\nN = 64\n'
              '[inputs.F0]\ndist = "uniform"\nlow = 22000.0\nhigh = 33000.0\ngroup = "soil"\n'
              '[inputs.B]\ndist = "uniform"\nlow = 9.0\nhigh = 13.0\ngroup = "soil"\n'
              '[inputs.a]\ndist = "uniform"\nlow = 0.2\nhigh = 0.3\n',
    "ishigami_events": '[study]\nmethod = "montecarlo"\nmodel = "ishigami"\noutputs = ["Y"]\n'
                       '[events.big]\noutput = "Y"\nmin = 1.0\n'
                       '[inputs.x1]\ndist = "uniform"\nlow = -3.0\nhigh = 3.0\n',
    "gain_event_with_gain_output": '[study]\nmethod = "montecarlo"\noutputs = ["G"]\n'
                                   '[events.spin]\noutput = "L_spin"\nmax = 2.0\n'
                                   '[inputs.F0]\ndist = "uniform"\nlow = 22000.0\n'
                                   'high = 33000.0\n',
    "settings": '[study]\nmethod = "montecarlo"\n[montecarlo]\nN = 10\nanalysis = ["pawn"]\n'
                'given_data_rows = 50\nnum_resamples = 2\nconf_level = 0.5\n'
                '[inputs.F0]\ndist = "uniform"\nlow = 22000.0\nhigh = 33000.0\n',
}


def compute():
    out = {}
    cwd = os.getcwd()
    os.chdir(REPO)   # the calibration's data file is named relative to where it is read
    try:
        for name in SHIPPED:
            out[f"studies/{name}"] = dump(load_study(f"studies/{name}"))
    finally:
        os.chdir(cwd)
    for name, text in INLINE.items():
        out[name] = dump(parse_study(text, path=f"inline/{name}.toml"))
    return out


@pytest.fixture(scope="module")
def golden():
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("name", [f"studies/{n}" for n in SHIPPED])
def test_shipped_study_parses_to_its_stored_dump(name, golden, monkeypatch):
    monkeypatch.chdir(REPO)
    s = load_study(name)
    assert dump(s) == golden[name]
    assert s.source == (REPO / name).read_text() and s.path == name


@pytest.mark.parametrize("name", list(INLINE))
def test_inline_study_parses_to_its_stored_dump(name, golden):
    s = parse_study(INLINE[name], path=f"inline/{name}.toml")
    assert dump(s) == golden[name]
    assert s.source == INLINE[name] and s.path == f"inline/{name}.toml"


def test_defaults_of_a_minimal_study(golden):
    d = golden["minimal"]
    assert (d["name"], d["seed"], d["description"], d["outputs"]) == ("minimal", 0, "",
                                                                       ["L_tot", "G"])
    assert d["model"] == {"spin": "constant", "engine": "matched", "gravity": True,
                          "v_opt": "poncelet"}
    assert d["gain"] == {"twin_drag": "poncelet", "thrust_loss": False,
                         "spinup_speed_loss": 0.05}
    assert (d["scenarios"], d["chunk_rows"], d["test_model"]) == ([{}], 65536, "spart")
    assert [s["row"] for s in golden["table1_default_rows"]["scenarios"]] == [1, 2, 3, 4, 5, 6]
    assert golden["table1_default_rows"]["outputs"] == []
    assert golden["uncertain_mass_in_row"]["scenarios"] == [{"M0": 453.0, "V_ent": 304.2,
                                                             "row": 3}]


# --- messages ---------------------------------------------------------------------------

BASE = ('[study]\nname = "v"\nmethod = "sobol"\nseed = 1\noutputs = ["L_tot"]\n'
        '[scenario]\nrow = 2\n[sobol]\nN = 64\n'
        '[inputs.F0]\ndist = "uniform"\nlow = 22000.0\nhigh = 33000.0\n')
MC = BASE.replace('"sobol"', '"montecarlo"').replace("[sobol]", "[montecarlo]")


def message(text, path="p.toml"):
    with pytest.raises(StudyError) as info:
        parse_study(text, path=path)
    return str(info.value)


def edit(text, old, new):
    assert old in text
    return text.replace(old, new)


CASES = {
    # [study]
    "study key": (edit(BASE, "seed = 1", "seed = 1\nbogus = 2"),
                  "p.toml: study.bogus: unknown key; allowed: description, method, model, name, "
                  "outputs, seed"),
    "outputs twice": (edit(BASE, '["L_tot"]', '["L_tot", "G", "L_tot", "G"]'),
                      "p.toml: study.outputs: 'G', 'L_tot' named more than once"),
    "outputs once twice": (edit(BASE, '["L_tot"]', '["L_tot", "L_tot"]'),
                           "p.toml: study.outputs: 'L_tot' named more than once"),
    "hidden name": (edit(BASE, 'name = "v"', 'name = ".v"'),
                    "p.toml: study.name: must not start with '.' (it names a folder: '.', '..' "
                    "or a hidden one); got '.v'"),
    "long name": (edit(BASE, 'name = "v"', f'name = "{"n" * 65}"'),
                  "p.toml: study.name: at most 64 characters (it names a folder); got 65"),
    "run key": (BASE + "[run]\nrows = 3\n", "p.toml: run.rows: unknown key; allowed: chunk_rows"),
    "top section": (BASE + "[bogus]\n", "p.toml: bogus: unknown section; allowed: "
                    + ", ".join(sorted(config.SECTIONS))),
    # [model]
    "model key": (BASE + "[model]\nengines = 1\n",
                  "p.toml: model.engines: unknown key; allowed: engine, gravity, spin, v_opt"),
    "engine": (BASE + '[model]\nengine = "jet"\n',
               "p.toml: model.engine: must be one of matched, constant_thrust; got 'jet'"),
    "v_opt name": (BASE + '[model]\nv_opt = "fast"\n',
                   "p.toml: model.v_opt: must be 'poncelet', 'numeric' or a speed [m/s]; "
                   "got 'fast'"),
    "v_opt zero": (BASE + "[model]\nv_opt = 0\n",
                   "p.toml: model.v_opt: a speed must be a number > 0 m/s; got 0"),
    "v_opt bool": (BASE + "[model]\nv_opt = true\n",
                   "p.toml: model.v_opt: a speed must be a number > 0 m/s; got True"),
    "v_opt list": (BASE + "[model]\nv_opt = [1]\n",
                   "p.toml: model.v_opt: a speed must be a number > 0 m/s; got [1]"),
    # [gain]
    "gain key": (BASE + "[gain]\nloss = 1\n",
                 "p.toml: gain.loss: unknown key; allowed: spinup_speed_loss, thrust_loss, "
                 "twin_drag"),
    "spinup text": (BASE + '[gain]\nspinup_speed_loss = "a"\n',
                    "p.toml: gain.spinup_speed_loss: must be a number in [0, 1); got 'a'"),
    "spinup one": (BASE + "[gain]\nspinup_speed_loss = 1\n",
                   "p.toml: gain.spinup_speed_loss: must be a number in [0, 1); got 1"),
    "thrust_loss": (BASE + "[gain]\nthrust_loss = 1\n",
                    "p.toml: gain.thrust_loss: must be true or false; got 1"),
    # [scenario]
    "scenario key": (edit(BASE, "row = 2", "row = 2\nbogus = 1"),
                     "p.toml: scenario.bogus: unknown key; allowed: M0, M_ch, V_ent, row, rows"),
    "rows bool": (edit(MC, "row = 2", "rows = [true]"),
                  "p.toml: scenario.rows: must be a list of Table 1 row numbers; got [True]"),
    "rows morris": (edit(BASE, "row = 2", "rows = [1, 2]").replace('"sobol"', '"morris"')
                    .replace("[sobol]\nN = 64", "[morris]"),
                    "p.toml: scenario.rows: method 'morris' takes one scenario; use 'row'"),
    "rows unknown": (edit(MC, "row = 2", "rows = [2, 7]"),
                     "p.toml: scenario.rows: 7 is not a Table 1 row; allowed: 1-6"),
    "masses equal": (edit(MC, "row = 2", "M0 = 100.0\nM_ch = 100.0"),
                     "p.toml: scenario: impossible, M_ch = 100 kg is not below M0 = 100 kg "
                     "(the propellant is part of the mass)"),
    "masses uncertain M_ch": (edit(MC, "row = 2", "M0 = 50.0") + '[inputs.M_ch]\ndist = '
                              '"uniform"\nlow = 10.0\nhigh = 60.0\n',
                              "p.toml: scenario: impossible, M_ch = 60 kg is not below M0 = "
                              "50 kg (the propellant is part of the mass)"),
    "masses uncertain M0": (edit(MC, "row = 2", "M_ch = 50.0") + '[inputs.M0]\ndist = '
                            '"uniform"\nlow = 40.0\nhigh = 200.0\n',
                            "p.toml: scenario: impossible, M_ch = 50 kg is not below M0 = 40 kg "
                            "(the propellant is part of the mass)"),
    "masses nominal": (edit(MC, "[scenario]\nrow = 2\n", "") + '[inputs.M_ch]\ndist = '
                       '"uniform"\nlow = 10.0\nhigh = 600.0\n',
                       "p.toml: scenario: impossible, M_ch = 600 kg is not below M0 = 533 kg "
                       "(the propellant is part of the mass)"),
    # sections of other methods
    "posterior in sobol": (BASE + '[posterior]\nfile = "x"\n',
                           "p.toml: " + config.POSTERIOR_REFUSED.format(method="sobol")),
    "posterior in shapley": (edit(BASE, "[sobol]\nN = 64", "[shapley]\nN = 64")
                             .replace('method = "sobol"', 'method = "shapley"')
                             + '[posterior]\nfile = "x"\n',
                             "p.toml: posterior: a section of method 'montecarlo', "
                             "'reliability', 'design', but study.method is 'shapley'"),
    "posterior in morris": (edit(BASE, "[sobol]\nN = 64", "[morris]")
                            .replace('method = "sobol"', 'method = "morris"')
                            + '[posterior]\nfile = "x"\n',
                            "p.toml: " + config.POSTERIOR_REFUSED.format(method="morris")),
    # a posterior stands for the inputs: its own check speaks, not "name an input"
    "posterior without inputs": (MC.split("[inputs.F0]")[0] + '[posterior]\nfile = "m.parquet"\n',
                                 "p.toml: posterior.file: m.parquet does not exist (run the "
                                 "calibration first)"),
    "support highest": (MC + '[inputs.k_rot]\ndist = "uniform"\nlow = 0.5\nhigh = 1.5\n',
                        "p.toml: inputs.k_rot: uniform(low=0.5, high=1.5) reaches 1.5 at its "
                        "highest quantile, outside the range of k_rot: input 'k_rot' must be "
                        "finite and in [0, 1); use a truncated or narrower distribution"),
    "data in sobol": ('[data]\nfile = "x"\n' + BASE,
                      "p.toml: data: a section of method 'calibration', but study.method is "
                      "'sobol'"),
    # events
    "gain event without gain output": (MC + '[events.e]\noutput = "G"\nmin = 0.1\n',
                                       None),
    "status event": (MC + '[events.e]\noutput = "status"\nmin = 0.1\n', None),
    # ishigami
    "ishigami fixed": ('[study]\nmethod = "montecarlo"\nmodel = "ishigami"\noutputs = ["Y"]\n'
                       '[fixed]\nF0 = 1.0\n[inputs.x1]\ndist = "uniform"\nlow = 0.0\n'
                       'high = 1.0\n',
                       "p.toml: study.model: 'ishigami' takes no [scenario], [fixed] or method "
                       "'table1'"),
    "ishigami table1": ('[study]\nmethod = "table1"\nmodel = "ishigami"\n',
                        "p.toml: study.model: 'ishigami' takes no [scenario], [fixed] or method "
                        "'table1'"),
    # variants
    "variant not a table": (edit(BASE, "[study]", "variants = [1]\n[study]"),
                            "p.toml: variants[0]: must be a table"),
    "variant key": (BASE + '[[variants]]\nname = "a"\nspin = "none"\n',
                    "p.toml: variants[0].spin: unknown key; allowed: gain, model, name"),
    "variant model table": (BASE + '[[variants]]\nname = "a"\nmodel = 3\n',
                            "p.toml: variants[0].model: must be a table [model]"),
    "variant gain table": (BASE + '[[variants]]\nname = "a"\ngain = 3\n',
                           "p.toml: variants[0].gain: must be a table [gain]"),
    "variant model value": (BASE + '[[variants]]\nname = "a"\nmodel = {spin = "fast"}\n',
                            "p.toml: variants[0].model.spin: must be one of none, constant, "
                            "routh, dynamic; got 'fast'"),
    "variant gain value": (BASE + '[[variants]]\nname = "a"\ngain = {thrust_loss = 2}\n',
                           "p.toml: variants[0].gain.thrust_loss: must be true or false; got 2"),
    "variant names": (BASE + '[[variants]]\nname = "a"\n[[variants]]\nname = "a"\n',
                      "p.toml: variants[1].name: 'a' is used twice"),
    # gas inputs
    "gas without gain output": (MC + '[inputs.k_gas]\ndist = "uniform"\nlow = 1.2\n'
                                'high = 1.3\n', None),
    "gas without thrust loss": (edit(MC, '["L_tot"]', '["G"]') + '[inputs.nu]\ndist = '
                                '"uniform"\nlow = 0.1\nhigh = 0.2\n[[variants]]\nname = "a"\n'
                                'model = {spin = "none"}\n',
                                "p.toml: inputs.nu: k_gas, nu, alpha_crit act only through the "
                                "thrust loss (7) of the spin gain, and thrust_loss is false in "
                                "[gain] and in every variant; set [gain] thrust_loss = true (or "
                                "in a variant) or remove the input"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_message_is_stored_whole(case, golden):
    text, expected = CASES[case]
    expected = expected if expected is not None else golden["messages"][case]
    assert message(text) == expected


def test_gas_input_acts_through_a_variants_thrust_loss():
    s = parse_study(edit(MC, '["L_tot"]', '["G"]') + '[inputs.nu]\ndist = "uniform"\n'
                    'low = 0.1\nhigh = 0.2\n[[variants]]\nname = "a"\n'
                    'gain = {thrust_loss = true}\n')
    assert [g["thrust_loss"] for _, _, g in s.variants] == [False, True]


def test_accepted_edges():
    ok = [edit(BASE, 'name = "v"', f'name = "a-b_c.{"d" * 58}"'),        # 64 characters
          BASE + "[model]\nv_opt = 0.5\n", BASE + '[model]\nv_opt = "numeric"\n',
          BASE + "[gain]\nspinup_speed_loss = 0\n",
          edit(MC, "row = 2", "M0 = 100.0\nM_ch = 99.0")]
    for text in ok:
        parse_study(text)
    assert parse_study(BASE + "[model]\nv_opt = 250\n").model["v_opt"] == 250
    assert message("x = ", path="<string>").startswith("<string>: not valid TOML")
    with pytest.raises(StudyError, match=r"^<string>: study\.method"):
        parse_study(edit(BASE, '"sobol"', '"fast"'))


# --- the method's settings ------------------------------------------------------------------


def settings(which, **table):
    return config._settings({which: table}, which)


def test_settings_types_and_ranges(monkeypatch):
    assert settings("sobol", replicates=1)["replicates"] == 1
    with pytest.raises(ValueError, match=r"^sobol\.replicates: must be >= 1; got 0$"):
        settings("sobol", replicates=0)
    with pytest.raises(ValueError, match=r"^montecarlo\.num_resamples: must be >= 2; got 1$"):
        settings("montecarlo", num_resamples=1)
    assert settings("calibration", nu=5.5)["nu"] == 5.5
    with pytest.raises(ValueError, match=r"^calibration\.nu: must be a number > 0; got 0$"):
        settings("calibration", nu=0)
    assert settings("montecarlo", analysis=["pawn", "delta"])["analysis"] == ["pawn", "delta"]
    with pytest.raises(ValueError, match=r"^montecarlo\.analysis: "):
        settings("montecarlo", analysis=["sobol"])
    with pytest.raises(TypeError, match=r"^montecarlo\.analysis: must be a list of names from "
                                        r"delta, pawn, rbd_fast; got 'pawn'$"):
        settings("montecarlo", analysis="pawn")
    assert settings("design", values=[1, 2])["values"] == [1, 2]
    assert settings("reliability", event="hit")["event"] == "hit"
    with pytest.raises(TypeError, match=r"^reliability\.event: must be a string; got 3$"):
        settings("reliability", event=3)
    assert settings("reliability", method="subset")["method"] == "subset"
    assert settings("sobol", second_order=False)["second_order"] is False
    assert settings("sobol") == config.METHOD_DEFAULTS["sobol"]
    # an upper bound (none of the registered methods has one yet)
    monkeypatch.setitem(config.REGISTRY["shapley"].ranges, "inner", (2, 5))
    assert settings("shapley", inner=5)["inner"] == 5
    with pytest.raises(ValueError, match=r"^shapley\.inner: must be <= 5; got 6$"):
        settings("shapley", inner=6)


@pytest.mark.parametrize(("v", "lo", "hi", "text"), [
    (0.0, 0, 1, "in (0, 1)"), (1, 0, 1, "in (0, 1)"), (True, 0, 1, "in (0, 1)"),
    (float("nan"), 0, 1, "in (0, 1)"), ("a", 0, 1, "in (0, 1)"),
    (2.0, 2, None, "> 2"), (3.0, None, 3, "< 3"),
])
def test_float_in_refuses(v, lo, hi, text):
    with pytest.raises(ValueError) as info:
        config._float_in(v, "m.k", lo, hi)
    assert str(info.value) == f"m.k: must be a number {text}; got {v!r}"


def test_float_in_accepts():
    assert config._float_in(0.5, "m.k", 0, 1) == 0.5
    value = config._float_in(1, "m.k", 0, 2)
    assert value == 1.0 and type(value) is float
    assert config._float_in(-7.0, "m.k", None, 3) == -7.0
    assert config._float_in(1e9, "m.k", 2, None) == 1e9
    assert config._float_in(0.0, "m.k", None, None) == 0.0


# --- reading the file ------------------------------------------------------------------------


def test_file_size_limit_is_one_mib(tmp_path):
    head = BASE.encode()
    path = tmp_path / "s.toml"
    path.write_bytes(head + b"#" * (config.STUDY_FILE_MAX - len(head) - 1) + b"\n")
    assert path.stat().st_size == config.STUDY_FILE_MAX
    assert load_study(path).name == "v"
    path.write_bytes(path.read_bytes() + b"\n")
    with pytest.raises(StudyError) as info:
        load_study(path)
    assert str(info.value) == f"{path}: larger than 1 MiB; not a study file"


def test_not_utf8_names_the_byte_and_line(tmp_path):
    path = tmp_path / "s.toml"
    path.write_bytes(b"[study]\n\n# caf\xe9\n")
    with pytest.raises(StudyError) as info:
        load_study(path)
    assert str(info.value) == (f"{path}: not UTF-8 text (byte 0xe9 on line 3); "
                               "save the study file as UTF-8")


def test_a_folder_or_a_device_is_not_a_study_file(tmp_path):
    with pytest.raises(StudyError) as info:
        load_study(tmp_path)
    assert str(info.value) == f"{tmp_path}: cannot read the study file (Is a directory)"
    with pytest.raises(StudyError) as info:
        load_study(os.devnull)
    assert str(info.value) == (f"{os.devnull}: not a regular file (a device, pipe or folder); "
                               "give a TOML study file")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="POSIX FIFOs")
def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "s.toml"
    os.mkfifo(fifo)
    result = []

    def load():
        try:
            load_study(fifo)
        except StudyError as e:
            result.append(str(e))

    reader = threading.Thread(target=load, daemon=True)
    reader.start()
    reader.join(10)
    if reader.is_alive():   # it waits for a writer: give it one, so the thread ends
        with open(fifo, "wb"):
            pass
        reader.join(10)
        pytest.fail("load_study waited on a FIFO for a writer")
    assert result == [f"{fifo}: not a regular file (a device, pipe or folder); "
                      "give a TOML study file"]


if __name__ == "__main__":   # regenerate tests/golden/config_studies.json
    sys.path.insert(0, str(REPO / "tests"))
    data = compute()
    data["messages"] = {}
    for case, (text, expected) in CASES.items():
        if expected is None:
            try:
                parse_study(text, path="p.toml")
            except StudyError as e:
                data["messages"][case] = str(e)
    GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
