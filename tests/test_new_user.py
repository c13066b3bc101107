"""What a new user meets, from the installed wheel in an unrelated folder (the `installed` and
`elsewhere` fixtures of conftest.py): how an arm is named on the command line, URDFs in every
command, refusals that say what to do, Ctrl-C, and outputs that are never lost."""

import subprocess

import pytest

from conftest import ROOT


def hybridgen(installed, *args, cwd):
    return subprocess.run([str(installed / "hybridgen"), *args], capture_output=True, text=True, cwd=cwd)


def one_line_refusal(result, *phrases):
    """Exit 2, one line on stderr holding every phrase, no traceback."""
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr
    for phrase in phrases:
        assert phrase in result.stderr, (phrase, result.stderr)


# --- item 1: a name or a path --------------------------------------------------------------


@pytest.mark.parametrize("name", ["panda", "puma560"])
def test_a_folder_never_hides_a_bundled_arm(installed, elsewhere, name):
    """`codegen panda --out panda` makes a folder called panda; the bare name is still the arm."""
    (elsewhere / name).mkdir()
    (elsewhere / name / "manifest.json").write_text("{}")
    result = hybridgen(installed, "mjcf", name, "--out", "model.xml", cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    assert f"<mujoco model=\"{name}\"" in (elsewhere / "model.xml").read_text()


def test_a_folder_is_never_an_arm_file(installed, elsewhere):
    (elsewhere / "panda").mkdir()
    (elsewhere / "panda" / "manifest.json").write_text("{}")
    one_line_refusal(
        hybridgen(installed, "mjcf", "panda/", "--out", "m.xml", cwd=elsewhere),
        "'panda/' is a folder, not an arm file",
        "give the arm file or URDF it was made from",
    )
    (elsewhere / "mine").mkdir()
    one_line_refusal(
        hybridgen(installed, "stability", "mine", cwd=elsewhere), "'mine' is a folder, not an arm file"
    )


def test_a_file_named_like_a_bundled_arm_is_ambiguous(installed, elsewhere):
    (elsewhere / "panda").write_text((ROOT / "arms" / "planar_3r.yaml").read_text())
    result = hybridgen(installed, "mjcf", "panda", "--out", "m.xml", cwd=elsewhere)
    one_line_refusal(result, "both the file ./panda and the bundled arm panda", "write ./panda for the file")
    assert not (elsewhere / "m.xml").exists()
    result = hybridgen(installed, "mjcf", "./panda", "--out", "m.xml", cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    assert '<mujoco model="planar_3r"' in (elsewhere / "m.xml").read_text()


def test_load_of_a_missing_folder_says_what_it_wants(installed, elsewhere):
    script = (
        "import hybridgen\n"
        "try:\n    hybridgen.load('panda')\n"
        "except FileNotFoundError as exc:\n    print(type(exc).__name__, exc)\n"
    )
    result = subprocess.run(
        [str(installed / "python"), "-c", script], capture_output=True, text=True, cwd=elsewhere
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        "NotAKitError hybridgen.load('panda'): panda does not exist; load wants a folder made by "
        "`hybridgen codegen panda --out panda`"
    ]
