"""Rewrite the stored golden values of tests/golden/ from the current code.

    python tests/golden/regenerate.py            # everything
    python tests/golden/regenerate.py streams    # only streams.json
    python tests/golden/regenerate.py messages   # only validation_messages.json
    python tests/golden/regenerate.py sobol lhs  # only those studies

Run it only for a deliberate change of a stream, an estimator or the model,
and commit the rewritten files in the same commit, saying why they moved
(see README.md here).  ``git diff tests/golden`` then shows what moved.
"""
from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tests/_golden.py
# this checkout's package, not another one installed (a worktree's, a second clone's)
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import _golden  # noqa: E402


def write_streams():
    path = _golden.GOLDEN / "streams.json"
    path.write_text(json.dumps(_golden.stream_values(), indent=1) + "\n")
    print(f"wrote {path}")


def write_messages():
    import test_validation_rules as rules
    rules.MESSAGES.write_text(json.dumps(rules.messages(), indent=1) + "\n", encoding="utf-8")
    print(f"wrote {rules.MESSAGES}")


def write_study(method):
    folder = _golden.GOLDEN / method
    folder.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        res = _golden.run_golden(method, Path(tmp) / method)
        for name in _golden.STUDIES[method][1]:
            res.tables[name].to_csv(_golden.table_file(method, name), index=False)
        if method != "table1":
            _golden.chunk_heads(res).to_csv(folder / "chunk_heads.csv", index=False)
        stored = json.loads(_golden.FINDINGS.read_text()) if _golden.FINDINGS.exists() else {}
        stored[method] = _golden.findings(res)
        _golden.FINDINGS.write_text(json.dumps(stored, indent=1, sort_keys=True,
                                               ensure_ascii=False) + "\n", encoding="utf-8")
    print(f"wrote {folder} and its findings in {_golden.FINDINGS.name}")


def main(argv):
    what = argv or ["streams", "messages", *_golden.STUDIES]
    unknown = set(what) - {"streams", "messages", *_golden.STUDIES}
    if unknown:
        raise SystemExit(f"unknown golden set(s) {sorted(unknown)}; "
                         f"allowed: streams, messages, {', '.join(_golden.STUDIES)}")
    for w in what:
        if w == "streams":
            write_streams()
        elif w == "messages":
            write_messages()
        else:
            write_study(w)


if __name__ == "__main__":
    main(sys.argv[1:])
