"""Command-line hygiene: every option is validated (exit 2, one line, no traceback), a sample
count is met or the report says what was evaluated and why, --help shows the defaults, and
`make help` lists the targets."""

import json
import re
import subprocess
import sys

import pytest

from conftest import ROOT


def hybridgen(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "hybridgen", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["stability", "an_hollerbach_2r", "--samples", "0"],
            "--samples: expected a whole number >= 1, got 0",
        ),
        (
            ["stability", "an_hollerbach_2r", "--samples", "-5"],
            "--samples: expected a whole number >= 1, got -5",
        ),
        (["stability", "an_hollerbach_2r", "--samples", "1e3"], "--samples: expected a whole number >= 1"),
        (["stability", "an_hollerbach_2r", "--seed", "1.5"], "--seed: expected a whole number >= 0"),
        (["stability", "an_hollerbach_2r", "--kp", "0"], "finite gains > 0, got '0'"),
        (["stability", "an_hollerbach_2r", "--kv", "nan"], "finite gains > 0, got 'nan'"),
        (["stability", "an_hollerbach_2r", "--kp", "1,2,3"], "expected 1 or 2 finite gains"),
        (["stability", "no_such_arm"], "neither a file nor a bundled arm (an_hollerbach_2r,"),
        (["robustness", "--fuzz-seconds", "0"], "--fuzz-seconds: expected a whole number >= 1"),
        (["codegen", "an_hollerbach_2r", "--real", "half"], "invalid choice: 'half'"),
        (["codegen", "missing.yaml"], "missing.yaml: cannot read"),
        (["bogus"], "invalid choice: 'bogus'"),
        # No abbreviation is taken for an option (allow_abbrev=False); the nearest name is suggested.
        (["stability", "an_hollerbach_2r", "--sample", "3"], "--sample 3 (did you mean --samples?)"),
        (["codegen", "an_hollerbach_2r", "--rea", "float"], "arguments: --rea float (did you mean --real?)"),
        (["codgen", "an_hollerbach_2r"], "(did you mean codegen?)"),
        (["codegen", "an_hollerbach_2r", "--real", "flaot"], "(did you mean float?)"),
        # new-user pass 13: codegen --kp was "did you mean --tip?"; a bundled arm in capitals
        (
            ["codegen", "panda", "--kp", "3"],
            "--kp 3 (--kp is an option of stability, certify, not of codegen)",
        ),
        (
            ["mjcf", "Panda"],
            "a bundled arm (an_hollerbach_2r, panda, planar_3r, puma560, stanford); did you mean panda?",
        ),
        # A required option mistyped: argparse names only the missing one; the typo is named too.
        (
            ["contact", "panda", "--scenaro", "table"],
            "required: --scenario (--scenaro is not an option: did you mean --scenario?)",
        ),
    ],
)
def test_bad_options_exit_2_with_one_line(tmp_path, args, message):
    result = hybridgen(*args, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_library_of_another_command_s_output_is_named(tmp_path):
    """--library given a stability output folder (outdir's manifest.json, no arm): tune said
    '--library swept was generated from None, not from laikago.urdf' (new-user pass 10, item 1);
    now which command wrote it and the kit inside it."""
    (tmp_path / "swept" / "library").mkdir(parents=True)
    spec = {"generator": "hybridgen 0.1.0", "kind": "stability", "files": ["library"], "sha256": {}}
    (tmp_path / "swept" / "manifest.json").write_text(json.dumps(spec))
    kit = ROOT / "generated" / "an_hollerbach_2r" / "manifest.json"
    (tmp_path / "swept" / "library" / "manifest.json").write_bytes(kit.read_bytes())
    tune = ["tune", "an_hollerbach_2r", "--stiffness", "1e3", "--library", "swept", "--out", "t"]
    result = hybridgen(*tune, cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert (
        result.stderr.splitlines()[-1]
        == (  # after the 2R's one note on its planar inertias
            "hybridgen: error: --library swept is the output of `hybridgen stability`, not a generated "
            "library; the library it ran is swept/library: give that"
        )
    )
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize(
    "command, default",
    [
        ("stability", "[default: 100000]"),
        ("stability", "[default: 400]"),
        ("codegen", "[default: generated/<name>]"),
        ("robustness", "[default: 10]"),
        ("paper", "[default: build/paper]"),
    ],
)
def test_help_shows_defaults(command, default):
    result = hybridgen(command, "--help")
    assert result.returncode == 0 and default in " ".join(result.stdout.split())


def test_report_says_how_many_samples_were_evaluated(tmp_path):
    """3 selection matrices of a 2-row task share the configurations: 10 requested -> 4 each."""
    result = hybridgen("stability", "an_hollerbach_2r", "--samples", "10", "--out", str(tmp_path / "s"))
    assert result.returncode == 0, result.stderr
    report = (tmp_path / "s" / "report.md").read_text()
    assert "12 samples (3 selection matrices x 4 configurations); 10 requested" in report
    summary = json.loads((tmp_path / "s" / "stability.json").read_text())
    assert (summary["samples"], summary["evaluated"]) == (10, 12)


def test_make_help_lists_targets():
    result = subprocess.run(["make", "-s", "-C", str(ROOT), "help"], capture_output=True, text=True)
    assert result.returncode == 0
    for target in (
        "codegen",
        "test",
        "test_update",
        "paper",
        "firmware-check",
        "robustness",
        "fuzz",
        "bench",
    ):
        assert f"\n  {target} " in "\n" + result.stdout, result.stdout


def test_help_says_each_thing_once_in_the_user_s_words():
    """codegen's arm is "or a URDF" once; tune's --samples default names no internal constant."""
    codegen = " ".join(hybridgen("codegen", "--help").stdout.split())
    assert codegen.count("a URDF") == 1, codegen
    tune = " ".join(hybridgen("tune", "--help").stdout.split())
    assert "--samples" in tune and re.search(r"\b[a-z_]+\.[A-Z][A-Z_]+\b", tune) is None, tune


def test_help_points_only_to_docs_that_ship():
    """No help text names a docs/*.md path (a wheel's user has no checkout); each topic it names
    as `hybridgen docs TOPIC` is one that ships (hybridgen.docs). A command with --out has
    --force, which its refusal of a hand-edited output tells the user to pass (new-user pass 4:
    certify, firmware-check, robustness and bench said so and had none)."""
    from hybridgen.base.resources import doc_topics

    commands = re.search(r"\{([a-z,-]+)\}", hybridgen("--help").stdout).group(1).split(",")
    assert "docs" in commands and len(commands) > 10
    for command in commands:
        text = " ".join(hybridgen(command, "--help").stdout.split())
        assert "docs/" not in text, (command, text)
        assert ("--out" in text) <= ("--force" in text), (command, text)
        for topic in re.findall(r"hybridgen docs ([a-z-]+)", text):
            assert topic in doc_topics(), (command, topic)
