"""The fuzz campaign of the `bivar-tf/1` and `bivar-camera/1` parsers, bounded for CI, and the
regression corpus of every input that ever failed (tests/core/corpus/, the issue's examples
among them). The mutator and the longer by-hand run are in fuzz_json.py."""
from __future__ import annotations

import pytest

import fuzz_json

# Fixed counts: about 15 s (tf, each accepted one integrated in every mode) and 5 s (camera) here.
COUNTS = {"tf": 6000, "camera": 20000, "api": 3000}


@pytest.mark.parametrize("path", fuzz_json.corpus_files("tf") + fuzz_json.corpus_files("camera"),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_corpus_input_ends_accepted_or_in_a_project_error(path):
    outcome = fuzz_json.EXERCISE[path.parent.name](path.read_bytes())
    assert outcome in ("accepted", "project_error")
    if path.name.startswith("issue-") and path.parent.name == "camera":
        assert outcome == "project_error"


def test_corpus_holds_the_issues_examples():
    names = {p.stem for p in fuzz_json.corpus_files("tf") + fuzz_json.corpus_files("camera")}
    assert {"issue-nested-1000-deep", "issue-not-utf8", "issue-integer-400-digits", "issue-type-list",
            "issue-string-opacity", "issue-position-1e308"} <= names


@pytest.mark.parametrize("kind", ["tf", "camera", "api"])
def test_fuzz_campaign_raises_only_project_errors(kind):
    counts = fuzz_json.campaign(kind, COUNTS[kind], seed=0)
    assert counts["inputs"] == COUNTS[kind]
    assert counts["other"] == 0, counts["failures"][:3]
    # The mutator reaches both sides: a campaign that only produced garbage would prove nothing.
    assert counts["accepted"] > 0.05 * counts["inputs"]
    assert counts["project_error"] > 0.5 * counts["inputs"]


def test_mutations_are_reproducible():
    assert list(fuzz_json.generate("tf", 50, seed=3)) == list(fuzz_json.generate("tf", 50, seed=3))
    assert list(fuzz_json.generate("tf", 50, seed=3)) != list(fuzz_json.generate("tf", 50, seed=4))
