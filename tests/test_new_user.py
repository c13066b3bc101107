"""What a new user meets, from the installed wheel in an unrelated folder (the `installed` and
`elsewhere` fixtures of conftest.py): how an arm is named on the command line, URDFs in every
command, refusals that say what to do, Ctrl-C, and outputs that are never lost."""

import hashlib
import json
import os
import shlex
import signal
import subprocess
import time
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest

from conftest import ROOT, committed_wall_summary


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
    assert f'<mujoco model="{name}"' in (elsewhere / "model.xml").read_text()


def test_a_folder_is_never_an_arm_file(installed, elsewhere):
    (elsewhere / "panda").mkdir()
    (elsewhere / "panda" / "manifest.json").write_text("{}")
    one_line_refusal(
        hybridgen(installed, "mjcf", "panda/", "--out", "m.xml", cwd=elsewhere),
        "'panda/' is a folder, not an arm file",
        "give the arm file or URDF it was made from",
    )
    # a kit whose manifest records its codegen command: the refusal says what it was made from
    command = "hybridgen codegen my.urdf --base base --tip tool --name arm"
    (elsewhere / "panda" / "manifest.json").write_text(json.dumps({"source": {"command": command}}))
    one_line_refusal(
        hybridgen(installed, "stability", "panda/", "--out", "s", cwd=elsewhere),
        "(this one: my.urdf --base base --tip tool --name arm)",
    )
    (elsewhere / "mine").mkdir()
    one_line_refusal(
        hybridgen(installed, "stability", "mine", cwd=elsewhere), "'mine' is a folder, not an arm file"
    )


def test_a_name_without_its_suffix_suggests_the_arm_file_beside_it(installed, elsewhere):
    """`codegen pr2_l` for the pr2_l.yaml of `import --out pr2_l.yaml`, with or without a folder
    pr2_l/ beside it, names the file (new-user pass 15: the refusal named neither); an MJCF
    output (<mujoco>) is not suggested."""
    (elsewhere / "pr2_l.yaml").write_text((ROOT / "arms" / "planar_3r.yaml").read_text())
    (elsewhere / "pr2_l.xml").write_text('<mujoco model="pr2_l"/>')
    one_line_refusal(
        hybridgen(installed, "stability", "pr2_l", cwd=elsewhere),
        "'pr2_l' is neither a file nor a bundled arm",
        "; did you mean pr2_l.yaml? (see",
    )
    (elsewhere / "pr2_l").mkdir()
    one_line_refusal(
        hybridgen(installed, "codegen", "pr2_l", cwd=elsewhere),
        "'pr2_l' is a folder, not an arm file; did you mean pr2_l.yaml? (see",
    )


def test_a_file_named_like_a_bundled_arm_is_ambiguous(installed, elsewhere):
    (elsewhere / "panda").write_text((ROOT / "arms" / "planar_3r.yaml").read_text())
    result = hybridgen(installed, "mjcf", "panda", "--out", "m.xml", cwd=elsewhere)
    one_line_refusal(result, "both the file ./panda and the bundled arm panda", "write ./panda for the file")
    assert not (elsewhere / "m.xml").exists()
    result = hybridgen(installed, "mjcf", "./panda", "--out", "m.xml", cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    assert '<mujoco model="planar_3r"' in (elsewhere / "m.xml").read_text()


def test_a_bare_name_says_when_a_local_file_of_that_name_exists(installed, elsewhere):
    """`panda` is the bundled arm even beside a panda.yaml of one's own, and a note says so; a
    panda.xml that is not a URDF (mjcf's own output, root <mujoco>) is no arm to mistake."""
    (elsewhere / "panda.yaml").write_text((ROOT / "arms" / "planar_3r.yaml").read_text())
    result = hybridgen(installed, "mjcf", "panda", "--out", "panda.xml", cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    assert '<mujoco model="panda"' in (elsewhere / "panda.xml").read_text()
    assert "note: panda is the bundled arm panda; for the local file write ./panda.yaml" in result.stderr
    (elsewhere / "panda.yaml").unlink()
    result = hybridgen(installed, "mjcf", "panda", "--out", "panda.xml", cwd=elsewhere)  # again
    assert result.returncode == 0 and "note:" not in result.stderr, result.stderr


def test_out_says_folder_or_file(installed, elsewhere):
    """--out DIR in every command that writes a folder, --out FILE in the two that write one
    file; a folder given for a FILE is refused, nothing written."""
    for command, kind in (("stability", "DIR"), ("codegen", "DIR"), ("mjcf", "FILE"), ("import", "FILE")):
        usage = " ".join(hybridgen(installed, command, "--help", cwd=elsewhere).stdout.split())
        assert f"--out {kind}" in usage, (command, usage)
    (elsewhere / "models").mkdir()
    for out in ("models", "new/"):
        one_line_refusal(
            hybridgen(installed, "mjcf", "panda", "--out", out, cwd=elsewhere),
            "is a folder; this command writes one file: name it (e.g. ",
            "model.xml)",
        )
    # import writes an arm file: the name it suggests is one (not model.xml)
    one_line_refusal(
        hybridgen(
            installed, "import", "x.urdf", "--base", "a", "--tip", "b", "--out", "models", cwd=elsewhere
        ),
        f"'models' is a folder; this command writes one file: name it (e.g. {Path('models') / 'arm.yaml'})",
    )
    assert not (elsewhere / "new").exists() and not any((elsewhere / "models").iterdir())


@pytest.mark.parametrize(
    "out, says",
    [
        ("afile/out", "cannot be written: afile is a file, not a folder"),
        (
            "/proc/hybridgen-out",
            "cannot be written: No such file or directory (/proc)",
        ),  # nothing can be made there
    ],
)
def test_an_out_that_cannot_be_written_is_one_line(installed, two_link, out, says):
    """Pass 11: --out under a file, or in a folder nobody may write in (read-only, another
    user's), ended every writing command in a FileExistsError or PermissionError traceback from
    the staging folder's mkdir. Now one line naming OUT, exit 2, nothing written."""
    (two_link / "afile").write_text("mine\n")
    for args in (
        ("codegen", "planar_3r"),
        ("stability", "planar_3r", "--samples", "7"),
        ("example",),
        ("mjcf", "planar_3r"),  # the two one-file outputs
        ("import", "two_link.urdf", *CHAIN, "--name", "arm2"),
    ):
        target = out + (".yaml" if args[0] in ("mjcf", "import") else "")
        result = hybridgen(installed, *args, "--out", target, cwd=two_link)
        assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
        # import warns first of the URDF's frame link without <inertial>, as it should
        assert result.stderr.splitlines()[-1] == f"hybridgen: error: {target}: {says}", result.stderr
        assert len(result.stderr.splitlines()) == (2 if args[0] == "import" else 1), result.stderr
    assert (two_link / "afile").read_text() == "mine\n"
    assert sorted(p.name for p in two_link.iterdir()) == ["afile", "gen.py", "two_link.urdf"]


def test_the_docs_ship_with_the_wheel(installed, elsewhere):
    """`hybridgen docs` lists the topics inside the installed package; `hybridgen docs TOPIC`
    prints one; the figures the docs show are there too."""
    listing = hybridgen(installed, "docs", cwd=elsewhere)
    assert listing.returncode == 0, listing.stderr
    folder = Path(listing.stdout.split(" is in ", 1)[1].split("/;", 1)[0])
    assert str(installed.parent) in str(folder) and "  arm-file  " in listing.stdout
    # the titles are a pip user's table of contents: no '(issue 23)' of a tracker they never saw
    assert "issue" not in listing.stdout, listing.stdout
    assert sorted(p.name for p in folder.glob("*.md")) == sorted(p.name for p in (ROOT / "docs").glob("*.md"))
    assert (folder / "paper" / "fig3_sufficient_condition.png").is_file()
    shown = hybridgen(installed, "docs", "arm-file", cwd=elsewhere)
    assert shown.stdout == (ROOT / "docs" / "arm-file.md").read_text()
    one_line_refusal(hybridgen(installed, "docs", "armfile", cwd=elsewhere), "(did you mean arm-file?)")
    # PyPI's page: the summary names both inputs; the long description (the README), whose
    # relative links cannot resolve there, says where the docs are once installed
    script = (
        "from importlib.metadata import metadata as m; d = m('hybridgen'); "
        "print(d['Summary']); print(d.get_payload())"
    )
    meta = subprocess.run(
        [str(installed / "python"), "-c", script], capture_output=True, text=True, cwd=elsewhere
    )
    summary, _, description = meta.stdout.partition("\n")
    assert "arm file or URDF" in summary and "DH arm file" not in summary, summary
    assert "ship in the package too: `hybridgen docs` lists them" in description


def test_load_of_a_missing_folder_says_what_it_wants(installed, elsewhere):
    """A missing folder, and another command's output folder: its manifest.json (outdir's, of
    kind stability, tune, ...) ended in 'ValueError: ... lists no formulations: it was written by
    an older hybridgen; run codegen again' (a Laikago leg's stability output, new-user pass 10,
    item 1); now which command wrote it, and the kit it holds where it holds one."""
    (elsewhere / "swept" / "library").mkdir(parents=True)
    (elsewhere / "tuned").mkdir()
    for folder, kind in (("swept", "stability"), ("tuned", "tune")):
        spec = {"generator": "hybridgen 0.1.0", "kind": kind, "files": [], "sha256": {}}
        (elsewhere / folder / "manifest.json").write_text(json.dumps(spec))
    kit_manifest = ROOT / "generated" / "planar_3r" / "manifest.json"
    (elsewhere / "swept" / "library" / "manifest.json").write_bytes(kit_manifest.read_bytes())
    # pass 11: after `hybridgen codegen planar_3r` (no --out), load('planar_3r') said to run the
    # codegen that had just run; it now names the default folder, which holds the kit
    (elsewhere / "generated" / "planar_3r").mkdir(parents=True)
    (elsewhere / "generated" / "planar_3r" / "manifest.json").write_bytes(kit_manifest.read_bytes())
    script = (
        "import hybridgen\n"
        "for folder in ('panda', 'swept', 'tuned', 'planar_3r'):\n"
        "    try:\n        hybridgen.load(folder)\n"
        "    except FileNotFoundError as exc:\n        print(type(exc).__name__, exc)\n"
    )
    result = subprocess.run(
        [str(installed / "python"), "-c", script], capture_output=True, text=True, cwd=elsewhere
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        "NotAKitError hybridgen.load('panda'): panda does not exist; load wants a folder made by "
        "`hybridgen codegen panda --out panda`",
        "NotAKitError hybridgen.load('swept'): swept is the output of `hybridgen stability`, not a "
        f"generated library; the library it ran is {Path('swept') / 'library'}: load that",
        "NotAKitError hybridgen.load('tuned'): tuned is the output of `hybridgen tune`, not a generated "
        "library; load wants a folder made by `hybridgen codegen ARM --out DIR`",
        "NotAKitError hybridgen.load('planar_3r'): planar_3r does not exist; generated/planar_3r holds a "
        "kit (where `hybridgen codegen planar_3r` writes without --out): load('generated/planar_3r')",
    ]


def test_load_of_a_kit_without_its_library_says_the_codegen_to_run(installed, elsewhere):
    """A kit copied without lib<name>.so (its C sources and manifest only, as committed in
    generated/): load named `make codegen`, which a pip user does not have; now the manifest's
    codegen command, with the folder as --out."""
    kit = elsewhere / "kit"
    kit.mkdir()
    for f in (ROOT / "generated" / "planar_3r").iterdir():
        if f.suffix in (".c", ".h", ".json"):
            (kit / f.name).write_bytes(f.read_bytes())
    script = (
        "import hybridgen\n"
        "try:\n    hybridgen.load('kit')\n"
        "except FileNotFoundError as exc:\n    print(type(exc).__name__, exc)\n"
    )
    result = subprocess.run(
        [str(installed / "python"), "-c", script], capture_output=True, text=True, cwd=elsewhere
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        "NotAKitError hybridgen.load('kit'): kit/libplanar_3r.so does not exist (the folder has the C "
        "sources, not the shared library codegen compiles): run `hybridgen codegen planar_3r --out kit`"
    ]


# --- item 2: a URDF in every command that takes an arm ------------------------------------

# Two revolute joints about z, 0.4 m and 0.3 m links, point masses at the link ends (a planar
# 2R arm in a URDF), a fixed tool joint at the end: small enough to generate in seconds.
TWO_LINK = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0.4 0 0"/><mass value="2"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <link name="lower"><inertial><origin xyz="0.3 0 0"/><mass value="1"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" iyz="0" ixz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="30" velocity="2"/></joint>
  <joint name="tool" type="fixed"><parent link="lower"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
</robot>
"""
CHAIN = ("--base", "base", "--tip", "tip", "--task", "x,y")


@pytest.fixture
def two_link(elsewhere):
    (elsewhere / "two_link.urdf").write_text(TWO_LINK)
    return elsewhere


def test_stability_and_mjcf_take_a_urdf(installed, two_link):
    result = hybridgen(
        installed,
        "stability",
        "two_link.urdf",
        *CHAIN,
        "--name",
        "arm2",
        "--samples",
        "6",
        "--out",
        "st",
        cwd=two_link,
    )
    assert result.returncode == 0, result.stderr
    assert "# Stability of arm2" in (two_link / "st" / "report.md").read_text()
    result = hybridgen(installed, "mjcf", "two_link.urdf", *CHAIN, "--out", "m.xml", cwd=two_link)
    assert result.returncode == 0, result.stderr
    assert "<mujoco model=" in (two_link / "m.xml").read_text()


@pytest.mark.parametrize(
    "command, phrases",
    [
        (
            ["safety"],
            [
                "no safety scenario",
                "written for the bundled arms panda and puma560",
                # the chain options too: without them the suggested command fails (pass 13)
                "for another arm, `hybridgen stability two_link.urdf --base base --tip tip --task x,y` maps",
            ],
        ),
        (
            ["contact", "--scenario", "wall"],
            [
                "scenario 'wall' is written for an_hollerbach_2r",
                "table, tilted for panda",
                # as typed, with the chain options, like safety's (pass 13: `ARM`, to be filled in)
                "for another arm, `hybridgen stability two_link.urdf --base base --tip tip --task x,y "
                "--contact NX,NY,NZ,K --rate HZ --delay 1`",
                "`hybridgen tune two_link.urdf --base base --tip tip --task x,y --stiffness K`",
            ],
        ),
    ],
)
def test_scenario_commands_take_a_urdf_and_say_which_arms_fit(installed, two_link, command, phrases):
    result = hybridgen(installed, command[0], "two_link.urdf", *CHAIN, *command[1:], cwd=two_link)
    one_line_refusal(result, *phrases)
    assert sorted(p.name for p in two_link.iterdir()) == ["gen.py", "two_link.urdf"]  # nothing written


def test_safety_names_a_bundled_arm_as_typed(installed, elsewhere):
    """Pass 13: `safety planar_3r` suggested `hybridgen stability /…/site-packages/hybridgen/arms/
    planar_3r.yaml`, the bundled file's path inside the installed package, not the name typed."""
    result = hybridgen(installed, "safety", "planar_3r", cwd=elsewhere)
    one_line_refusal(result, "for another arm, `hybridgen stability planar_3r` maps")
    assert "site-packages" not in result.stderr and "planar_3r.yaml" not in result.stderr


def test_urdf_options_are_checked_the_same_way_everywhere(installed, two_link):
    required = {
        "tune": ["--stiffness", "1e3:1e5"],
        "certify": ["--formulation", "min_norm", "--box", "q1=0:1"],
    }
    # import too: argparse's 'the following arguments are required' named no link (pass 6, G1)
    for command in ("import", "codegen", "stability", "mjcf", "safety", "tune", "certify"):
        one_line_refusal(
            hybridgen(
                installed, command, "two_link.urdf", *required.get(command, []), "--out", "x", cwd=two_link
            ),
            "a URDF needs --base LINK and --tip LINK",
        )
    one_line_refusal(
        hybridgen(installed, "stability", "panda", "--tip", "x", cwd=two_link), "applies to a URDF"
    )


@pytest.mark.parametrize("command", [["tune", "--stiffness", "1e3:1e4"], ["certify"]], ids=lambda c: c[0])
def test_every_formulation_option_takes_any_case(installed, elsewhere, command):
    """`tune --formulation MIN_NORM` was taken and `certify --formulation MIN_NORM` refused
    (invalid choice, pass 14): both take the C header's spelling. The refusal that follows is the
    box's, after the formulation was parsed."""
    result = hybridgen(
        installed, command[0], "an_hollerbach_2r", "--formulation", "MIN_NORM", *command[1:],
        "--box", "q9=0:1", cwd=elsewhere,
    )  # fmt: skip
    one_line_refusal(result, "--box: unknown joint 'q9'")
    assert "--formulation" not in result.stderr


def test_a_urdf_without_base_and_tip_is_told_where_its_chains_start_and_end(tmp_path):
    """Centauro has 56 links: 'a URDF needs --base LINK and --tip LINK' sent the user into the
    file. The refusal names the root and the links ending a chain, the deepest first (the
    tool, 3 joints down, before a camera fixed to the base)."""
    from hybridgen.arm.armfile import ArmFileError
    from hybridgen.kit.codegen import load_arm

    camera = '<link name="camera"/><joint name="c" type="fixed"><parent link="base"/><child link="camera"/>'
    camera += "</joint>"
    path = tmp_path / "r.urdf"
    path.write_text(TWO_LINK.replace("</robot>", camera + "\n</robot>"))
    with pytest.raises(ArmFileError) as refused:
        load_arm(path, tip="tip")
    assert str(refused.value).endswith(
        "a URDF needs --base LINK and --tip LINK (its root link base; links ending a chain: tip, camera)"
    ), str(refused.value)


# --- item 9: names and silent defaults ------------------------------------------------------


def test_default_name_is_robot_and_tip_and_says_so(installed, two_link):
    result = hybridgen(installed, "import", "two_link.urdf", "--base", "base", "--tip", "tip", cwd=two_link)
    assert result.returncode == 0, result.stderr
    assert "\nname: two_link_tip\n" in result.stdout
    # a robot named as its ROS package (the Z1's z1_description, pass 11) drops the suffix
    from hybridgen.arm import urdf

    assert urdf.default_name("z1_description", "gripperStator") == "z1_gripperstator"
    assert 'note: the arm is named two_link_tip (robot "two_link", tip "tip"); --name NAME' in result.stderr
    # six task rows (the default) for two joints: said in plain words, at the option, not at a
    # line of the equivalent arm file the user never wrote
    note = next(line for line in result.stderr.splitlines() if "6 task rows for 2 joints" in line)
    assert note.startswith("two_link.urdf: task (all six rows: --task not given): note: "), note
    assert "more task rows than joints, so the task cannot be met everywhere" in note
    assert "[as arm file]" not in note
    # the docs give the same default (they said "the robot's name" after the rule had changed)
    docs = (ROOT / "docs" / "arm-file.md").read_text()
    assert "`<robot>_<tip>`" in docs and "robot's name made a C identifier" not in docs


def test_a_task_row_no_joint_moves_gets_a_note_naming_it(installed, two_link):
    """A task row whose row of J is zero everywhere (z of a planar arm turning about z; the x
    row of a quadruped leg whose joints all turn about x, new-user pass 16: codegen was silent
    and stability's ORIGINAL then failed on every sample) gets one note naming it; the rows the
    joints move get none."""
    task = ("--task", "x,y,z,rz")
    result = hybridgen(
        installed, "import", "two_link.urdf", "--base", "base", "--tip", "tip", *task, cwd=two_link
    )
    assert result.returncode == 0, result.stderr
    notes = [line for line in result.stderr.splitlines() if "no joint moves the tool" in line]
    assert len(notes) == 1, result.stderr
    assert notes[0].startswith(
        "two_link.urdf: --task x,y,z,rz: note: task row z: no joint moves the tool"
    ), notes
    assert notes[0].endswith("so it can be neither position- nor force-controlled; leave it out of the task")
    result = hybridgen(
        installed, "import", "two_link.urdf", "--base", "base", "--tip", "tip", *CHAIN[4:], cwd=two_link
    )
    assert result.returncode == 0 and "no joint moves the tool" not in result.stderr, result.stderr


def test_placeholder_limits_get_one_line_naming_joints_and_what_is_used(installed, two_link):
    """±10 rad (beyond a turn) and effort 1000 (a round number) are kept but named; effort 0 is
    URDF's "not given": no effort limit. One warning line for all of them; real limits: none."""
    clean = hybridgen(installed, "import", "two_link.urdf", *CHAIN, cwd=two_link)
    assert clean.returncode == 0 and "placeholder" not in clean.stderr, clean.stderr
    urdf = TWO_LINK.replace('lower="-3" upper="3" effort="50"', 'lower="-10" upper="10" effort="1000"')
    (two_link / "placeholder.urdf").write_text(urdf.replace('effort="30"', 'effort="0"'))
    (two_link / "both.urdf").write_text(urdf.replace('effort="30"', 'effort="1000"'))
    result = hybridgen(installed, "import", "placeholder.urdf", *CHAIN, cwd=two_link)
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stderr.splitlines() if "look like placeholders" in line]
    assert len(lines) == 1, result.stderr
    for phrase in (
        "'shoulder' position [-10, 10] rad, beyond a full turn: used as given",
        "'shoulder' effort 1000 N m, a round number: used as given",
        "'elbow' effort 0: no effort limit is used",
    ):
        assert phrase in lines[0], (phrase, lines[0])
    assert "limits: [-10 rad, 10 rad]" in result.stdout and "effort: 1000" in result.stdout
    # a reason shared by joints is said once, naming them all (a 30-joint URDF of effort 0 gave
    # one long line repeating it 30 times)
    both = hybridgen(installed, "import", "both.urdf", *CHAIN, cwd=two_link)
    line = next(line for line in both.stderr.splitlines() if "look like placeholders" in line)
    assert "'shoulder', 'elbow' effort 1000 N m, a round number: used as given" in line, line
    assert line.count("a round number") == 1, line


def test_placeholder_inertia_gets_one_line_naming_links(installed, two_link):
    """Pass 10: simple_humanoid's links all have ixx = iyy = izz = 1 kg m^2 (a 0.4 kg forearm
    would need a radius of gyration of 1.6 m), and import took it without a word; M and every
    gain tuned on it rest on it. Now one warning names the links; a measured inertia gets none
    (the test above's clean import)."""
    unit = 'ixx="1" iyy="1" izz="1" ixy="0" iyz="0" ixz="0"'
    urdf = TWO_LINK.replace('ixx="0.001" iyy="0.001" izz="0.001" ixy="0" iyz="0" ixz="0"', unit, 1)
    (two_link / "unit.urdf").write_text(urdf)
    result = hybridgen(installed, "import", "unit.urdf", *CHAIN, cwd=two_link)
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stderr.splitlines() if "diag(1, 1, 1)" in line]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("unit.urdf: <inertia>: warning: 1 link with the inertia tensor"), lines[0]
    assert lines[0].count("link '") == 1 and "link 'upper' (2 kg)" in lines[0], lines[0]
    clean = hybridgen(installed, "import", "two_link.urdf", *CHAIN, cwd=two_link)
    assert "diag(1, 1, 1)" not in clean.stderr, clean.stderr


@pytest.mark.parametrize(
    "args, phrases",
    [
        (
            ["--base", "base", "--tip", "tip", "--task", ""],
            ["argument --task", "leave --task out for all six"],
        ),
        (["--base", "base", "--tip", "tip", "--task", "x,,y"], ["argument --task", "got 'x,,y'"]),
        # pass 17: a swap or a duplicate was refused by the arm file made from the URDF, with the
        # line of a file the user never sees ("two_link.urdf [as arm file]:11: task: ...")
        (
            ["--base", "base", "--tip", "tip", "--task", "y,x"],
            ["argument --task: each row once, in the order x,y,z,rx,ry,rz: write --task x,y (got 'y,x')"],
        ),
        (
            ["--base", "base", "--tip", "tip", "--task", "x,x"],
            ["argument --task", "write --task x (got 'x,x')"],
        ),
        (["--base", "tip", "--tip", "base"], ["'tip' is below 'base': swap --base and --tip"]),
        (["--base", "base", "--tip", "lowr"], ["--tip lowr: no link of that name; did you mean 'lower'?"]),
    ],
)
def test_urdf_options_refused_with_what_to_do(installed, two_link, args, phrases):
    one_line_refusal(hybridgen(installed, "import", "two_link.urdf", *args, cwd=two_link), *phrases)


@pytest.mark.parametrize(
    "task, says", [(("y", "x"), "write x,y (got y,x)"), (("x", "x"), "write x (got x,x)")]
)
def test_a_task_out_of_order_from_python_names_the_option(tmp_path, task, says):
    """load_arm(task=...), what --task becomes: checked on the URDF, not by the arm file made
    from it (pass 17: 'r.urdf [as arm file]:11: task: duplicate rows in ['x', 'x']')."""
    from hybridgen.arm.armfile import ArmFileError
    from hybridgen.kit.codegen import load_arm

    path = tmp_path / "r.urdf"
    path.write_text(TWO_LINK)
    with pytest.raises(ArmFileError) as refused:
        load_arm(path, base="base", tip="tip", task=task)
    assert str(refused.value) == f"{path}: --task: each row once, in the order x,y,z,rx,ry,rz: {says}", str(
        refused.value
    )


def test_a_wrong_gain_names_its_option(installed, two_link):
    result = hybridgen(installed, "stability", "two_link.urdf", *CHAIN, "--kv", "1,2,3", cwd=two_link)
    one_line_refusal(result, "--kv: expected 1 or 2 finite gains > 0, got '1,2,3'")


def test_xml_with_a_robot_root_is_a_urdf_and_xacro_is_refused(installed, two_link):
    (two_link / "two_link.xml").write_text(TWO_LINK)
    result = hybridgen(installed, "import", "two_link.xml", *CHAIN, "--name", "x", cwd=two_link)
    assert result.returncode == 0 and "\nname: x\n" in result.stdout, result.stderr
    xacro = TWO_LINK.replace(
        '<robot name="two_link">', '<robot name="two_link" xmlns:xacro="http://www.ros.org/wiki/xacro">'
    )
    (two_link / "arm.urdf.xacro").write_text(
        xacro.replace('<link name="tip"/>', '<xacro:property name="l" value="1"/>')
    )
    (two_link / "arm.urdf").write_text(
        xacro.replace('<link name="tip"/>', '<xacro:property name="l" value="1"/>')
    )
    one_line_refusal(
        hybridgen(installed, "codegen", "arm.urdf.xacro", *CHAIN, cwd=two_link),
        "arm.urdf.xacro: is xacro, not URDF: run xacro first (xacro arm.urdf.xacro > arm.urdf)",
    )
    one_line_refusal(
        hybridgen(installed, "mjcf", "arm.urdf", *CHAIN, "--out", "m.xml", cwd=two_link), "run xacro first"
    )


def test_make_targets_name_each_output_folder():
    """`make safety` runs two arms: each gets its own --out, the folder itself."""
    result = subprocess.run(["make", "-n", "-s", "-C", str(ROOT), "safety"], capture_output=True, text=True)
    lines = [line for line in result.stdout.splitlines() if "hybridgen safety" in line]
    assert len(lines) == 2 and all(
        line.split()[2] == line.split()[-1].rsplit("/", 1)[1] for line in lines
    ), lines


# --- item 7: the kit says which robot it is -------------------------------------------------


def chain_joints(urdf_text: str, base: str, tip: str) -> list[str]:
    """The names of the movable joints from ``base`` down to ``tip``, in order, read with the
    standard library's xml.etree (not hybridgen's reader): the reference for q's order."""
    root = ElementTree.fromstring(urdf_text)
    above = {j.find("child").get("link"): j for j in root.findall("joint")}
    joints, link = [], tip
    while link != base:
        joints.append(above[link])
        link = joints[-1].find("parent").get("link")
    movable = ("revolute", "continuous", "prismatic")
    return [j.get("name") for j in reversed(joints) if j.get("type") in movable]


def test_a_urdf_kit_says_which_robot_it_is_and_how_to_make_it_again(installed, two_link, tmp_path):
    """Header and manifest name the URDF (base name, sha256 of its bytes: hashlib the reference),
    the chain's links and q's joints in order (xml.etree); the header's command, run by a user in
    another folder on a copy of the URDF, makes the same sources byte for byte."""
    args = (*CHAIN, "--name", "arm2", "--real", "float")
    result = hybridgen(installed, "codegen", "two_link.urdf", *args, "--out", "kit", cwd=two_link)
    assert result.returncode == 0, result.stderr
    sha = hashlib.sha256(TWO_LINK.encode()).hexdigest()
    joints = chain_joints(TWO_LINK, "base", "tip")
    assert joints == ["shoulder", "elbow"]  # the reference read what the URDF says
    kit = two_link / "kit"
    manifest = json.loads((kit / "manifest.json").read_text())
    source = manifest["source"]
    assert (source["file"], source["sha256"], source["format"]) == ("two_link.urdf", sha, "urdf")
    assert (source["base_link"], source["tip_link"], source["bundled"]) == ("base", "tip", False)
    assert [j["name"] for j in manifest["joints"]] == joints
    # the fixed joint "tool" after the last joint is the tool frame (its origin, 0.3 m along x)
    assert source["tool_frame"] == {"xyz": [0.3, 0.0, 0.0], "rpy": [0.0, 0.0, 0.0]}
    command = "hybridgen codegen two_link.urdf --base base --tip tip --task x,y --name arm2 --real float"
    assert source["command"] == command
    header = (kit / "arm2.h").read_text()
    assert f"from two_link.urdf (the chain base -> tip), sha256\n * {sha}.\n" in header
    assert f"\n *   {command} --out <this folder>\n" in header
    for i, name in enumerate(joints):
        assert f"\n *   [{i}] {name} (revolute)\n" in header
    for name in ("arm2.c", "CMakeLists.txt", "arm2.mk"):
        assert f"{command} --out <this folder>" in (kit / name).read_text(), name
    assert not any(str(two_link) in (kit / f).read_text() for f in manifest["sha256"])  # base name only
    again = tmp_path / "user"
    again.mkdir()
    (again / "two_link.urdf").write_text(TWO_LINK)
    words = shlex.split(command)
    result = hybridgen(installed, *words[1:], "--out", "mine", cwd=again)
    assert result.returncode == 0, result.stderr
    for name in manifest["sha256"]:
        assert (again / "mine" / name).read_bytes() == (kit / name).read_bytes(), name


def test_an_arm_file_kit_gives_its_frames_and_joints_as_the_file_does(tmp_path):
    """An arm file's kit (in-process: manifest and sources): the file's base name and sha256, its
    base and tool frames as written (yaml.safe_load the reference), joint names where it gives
    them, and the command for a user's file (by its name) and for a bundled arm (by the arm's)."""
    import yaml

    from hybridgen.arm import armfile
    from hybridgen.kit import emit

    text = (
        "name: two_r\nconvention: standard\ngravity: [0, 0, -9.81]\ntask: [x, y]\n"
        "base: {xyz: [0.1, -0.2, 0.3], rpy: [0.05, -0.1, 0.5]}\ntool: {xyz: [0.25, 0, 0.01]}\njoints:\n"
        "  - {name: hip, type: revolute, a: 0.4, alpha: 0, d: 0, theta: 0, mass: 1, com: [-0.2, 0, 0],\n"
        "     inertia: [0.01, 0.01, 0.01, 0, 0, 0]}\n"
        "  - {type: revolute, a: 0.3, alpha: 0, d: 0, theta: 0, mass: 1, com: [-0.15, 0, 0],\n"
        "     inertia: [0.01, 0.01, 0.01, 0, 0, 0]}\n"
    )
    path = tmp_path / "deep" / "folder" / "two_r.yaml"
    path.parent.mkdir(parents=True)
    path.write_text(text)
    given = yaml.safe_load(text)
    spec = emit.manifest(armfile.load(path, strict_inertia=True), [], "double")
    files = emit.render(spec, [])
    source = spec["source"]
    assert (source["file"], source["format"], source["bundled"]) == ("two_r.yaml", "arm file", False)
    assert source["sha256"] == hashlib.sha256(text.encode()).hexdigest()
    assert source["base_frame"] == given["base"]
    assert source["tool_frame"] == {"xyz": given["tool"]["xyz"], "rpy": [0, 0, 0]}  # rpy: the default
    assert [j["name"] for j in spec["joints"]] == [j.get("name") for j in given["joints"]]
    assert source["command"] == "hybridgen codegen two_r.yaml --strict-inertia"
    header = files["two_r.h"]
    assert "from two_r.yaml, sha256\n * " + source["sha256"] in header
    assert "\n *   hybridgen codegen two_r.yaml --strict-inertia --out <this folder>\n" in header
    assert "xyz [0.1, -0.2, 0.3] m, rpy [0.05, -0.1, 0.5] rad" in header
    # the file gives no limits, and the joint list says so (pass 15's continuous joint)
    unnamed = "joints[1] of the arm file, unnamed (revolute, no limits)"
    assert f"\n *   [0] hip (revolute, no limits)\n *   [1] {unnamed}\n" in header
    assert not any(str(tmp_path) in f for f in files.values())  # base name only
    # a bundled arm, wherever its file lies, is regenerated by its name
    bundled = tmp_path / "panda.yaml"
    bundled.write_bytes((ROOT / "arms" / "panda.yaml").read_bytes())
    assert emit.manifest(armfile.load(bundled), [], "float")["source"]["command"] == (
        "hybridgen codegen panda --real float"
    )


def test_a_kit_of_an_imported_arm_file_names_the_urdf_chain(tmp_path):
    """The arm file import writes records the URDF (base name, sha256: hashlib the reference)
    and its chain; a kit made from that arm file, not from the URDF, states them too (manifest
    and header), so the usual path (import, review, codegen the arm file) still says which robot."""
    from hybridgen.arm import armfile, urdf
    from hybridgen.kit import emit

    (tmp_path / "two_link.urdf").write_text(TWO_LINK)
    text, _ = urdf.to_arm_file(tmp_path / "two_link.urdf", "base", "tip", ("x", "y"), "arm2")
    (tmp_path / "reviewed.yaml").write_text(text)
    spec = emit.manifest(armfile.load(tmp_path / "reviewed.yaml"), [], "double")
    sha = hashlib.sha256(TWO_LINK.encode()).hexdigest()
    assert spec["source"]["imported_from"] == {
        "urdf": "two_link.urdf",
        "sha256": sha,
        "base_link": "base",
        "tip_link": "tip",
    }
    header = " ".join(emit.render(spec, [])["arm2.h"].replace(" * ", " ").split())
    assert f"made from the chain base -> tip of the URDF two_link.urdf (sha256 {sha})" in header


@pytest.mark.parametrize("name", ["an_hollerbach_2r", "panda"])
def test_committed_kits_name_their_bundled_arm_file(name):
    import yaml

    arm_file = ROOT / "arms" / f"{name}.yaml"
    given = yaml.safe_load(arm_file.read_text())
    manifest = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
    source = manifest["source"]
    assert source["file"] == f"{name}.yaml" and source["bundled"] is True
    assert source["sha256"] == hashlib.sha256(arm_file.read_bytes()).hexdigest()
    zero = {"xyz": [0, 0, 0], "rpy": [0, 0, 0]}
    assert source["base_frame"] == {**zero, **given.get("base", {})}
    assert source["tool_frame"] == {**zero, **given.get("tool", {})}
    assert len(manifest["joints"]) == len(given["joints"])
    header = (ROOT / "generated" / name / f"{name}.h").read_text()
    assert f"\n *   hybridgen codegen {name} --out <this folder>\n" in header[:800]


def test_names_from_a_urdf_cannot_end_a_comment(tmp_path):
    """A joint or file name with */ or a newline stays inside the header's comments: the header
    compiles (gcc -fsyntax-only with the project's strict flags)."""
    import dataclasses
    import shutil

    from hybridgen.arm import armfile
    from hybridgen.kit import build, emit

    if shutil.which("gcc") is None:
        pytest.skip("gcc not found")
    arm = armfile.load(ROOT / "arms" / "planar_3r.yaml")
    hostile = "x*/ int oops;\n#error"
    joints = tuple(dataclasses.replace(j, name=f"{hostile}{i}") for i, j in enumerate(arm.joints))
    source = armfile.Source(f"{hostile}.urdf", "0" * 64, hostile, hostile, ("--base", hostile))
    arm = dataclasses.replace(arm, joints=joints, source=source)
    files = emit.render(emit.manifest(arm, [], "double"), [])
    (tmp_path / "planar_3r.h").write_text(files["planar_3r.h"])
    (tmp_path / "use.c").write_text('#include "planar_3r.h"\nint main(void) { return PLANAR_3R_NQ - 3; }\n')
    result = subprocess.run(
        ["gcc", *build.STRICT_FLAGS, "-fsyntax-only", "use.c"], cwd=tmp_path, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    for name in ("CMakeLists.txt", "planar_3r.mk"):  # '#' comments, up to the command: none broken
        lines = files[name].splitlines()
        head = lines[: next(i for i, line in enumerate(lines) if "--out <this folder>" in line) + 1]
        assert len(head) >= 4 and all(line.startswith("# ") for line in head), head


def test_an_imported_arm_file_says_its_armature_is_zero_and_how_to_add_one(tmp_path):
    """Pass 11: a Kinova arm's last joint is 7.8e-4 kg m^2 in its URDF (kv T / M_ii = 51 at kv = 40
    and 1 kHz: "too fast for the rate"), and tune gave kp = 0.45 N m/rad: the gains of an arm
    without its gearboxes, which a URDF cannot describe. The imported file says so, and the field
    it names works: armature a on joint 1 adds a to M[0, 0] and nothing else."""
    from hybridgen.arm import armfile, urdf
    from hybridgen.evidence import reference

    (tmp_path / "two_link.urdf").write_text(TWO_LINK)
    text, _ = urdf.to_arm_file(tmp_path / "two_link.urdf", "base", "tip", ("x", "y"))
    head = [line for line in text.splitlines() if line.startswith("#")]
    assert any("no rotor inertia: every armature is 0" in line for line in head), head
    assert any("armature: (rotor inertia) x (gear ratio)^2, kg m^2" in line for line in head), head
    first = text.index("    type: ")
    geared = text[:first] + "    armature: 0.05\n" + text[first:]
    q = np.array([0.3, -0.7])
    plain = reference.inertia(armfile.parse(text.encode(), "a.yaml"), q)
    added = reference.inertia(armfile.parse(geared.encode(), "a.yaml"), q)
    assert added - plain == pytest.approx(np.diag([0.05, 0.0]), abs=1e-15)


def test_mjcf_joints_carry_the_urdf_joint_names(installed, two_link):
    """`hybridgen mjcf` on a URDF: its joints are the URDF's chain joints in order (xml.etree of
    both files); the one sensor is the force sensor docs/contact.md says."""
    result = hybridgen(installed, "mjcf", "two_link.urdf", *CHAIN, "--out", "m.xml", cwd=two_link)
    assert result.returncode == 0, result.stderr
    model = ElementTree.parse(two_link / "m.xml").getroot()
    assert [j.get("name") for j in model.iter("joint")] == chain_joints(TWO_LINK, "base", "tip")
    sensors = [(s.tag, s.get("name"), s.get("site")) for s in model.find("sensor")]
    assert sensors == [("force", "tool_force", "tool")]
    assert "a force sensor `tool_force` at it" in (ROOT / "docs" / "contact.md").read_text()
    assert "from two_link.urdf (the chain base -> tip), sha256 " in (two_link / "m.xml").read_text()


def test_mujoco_reads_a_real_urdf_joint_names():
    """UR5 of example-robot-data (tests/test_urdf.py's case): MuJoCo's joint names, in its joint
    order, are the URDF's chain joints (xml.etree)."""
    mujoco = pytest.importorskip("mujoco")
    from test_urdf import ROBOTS, _distribution_found, robots_folder

    from hybridgen.analysis import mjcf
    from hybridgen.kit.codegen import load_arm

    if not _distribution_found("example-robot-data"):  # the URDF only: no Pinocchio needed here
        message = "missing example-robot-data: pip install example-robot-data (the `test` extra)"
        pytest.fail(message) if os.environ.get("CI") else pytest.skip(message)
    _, relative, base, tip, _ = next(r for r in ROBOTS if r[0] == "ur5")
    path = robots_folder() / relative
    model = mujoco.MjModel.from_xml_string(mjcf.model_xml(load_arm(path, base=base, tip=tip)))
    names = [model.joint(i).name for i in range(model.njnt)]
    assert names == chain_joints(path.read_text(), base, tip) and len(names) == 6


# --- item 5: the example ships with the wheel -------------------------------------------------


def test_the_example_is_copied_out_of_the_wheel_and_never_over_a_users_files(installed, elsewhere):
    """`hybridgen example --out DIR` writes the example's files as the checkout holds them; it
    builds against a kit and its verdict is OK; a later run refuses to discard an edit, and a
    folder holding a user's files is never written into."""
    result = hybridgen(installed, "example", "--out", "loop", cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    shipped = sorted(p.name for p in (ROOT / "examples" / "control_loop").iterdir())
    assert sorted(p.name for p in (elsewhere / "loop").iterdir()) == sorted([*shipped, "manifest.json"])
    for name in shipped:
        assert (elsewhere / "loop" / name).read_bytes() == (
            ROOT / "examples" / "control_loop" / name
        ).read_bytes()
    kit = ROOT / "generated" / "planar_3r"
    made = subprocess.run(
        ["make", "-s", "-C", "loop", f"ARM_DIR={kit}", f"BUILD={elsewhere / 'build'}"],
        cwd=elsewhere,
        capture_output=True,
        text=True,
    )
    assert made.returncode == 0, made.stderr
    run = subprocess.run([str(elsewhere / "build" / "control_loop")], capture_output=True, text=True)
    assert run.returncode == 0 and "\nOK: the held rows stayed within" in run.stdout, run.stdout
    # without ARM_DIR the copy's default is the checkout's generated/an_hollerbach_2r, which a pip
    # user does not have: make says how to get a kit (pass 14: it named only the missing folder)
    bare = subprocess.run(["make", "-s", "-C", "loop"], cwd=elsewhere, capture_output=True, text=True)
    assert bare.returncode != 0 and "hybridgen codegen ARM --out KIT" in bare.stderr, bare.stderr
    for bad in (["--gain-scale"], ["--gain-scale", "abc"], ["--gainscale", "0.1"], ["0.1"]):
        refused = subprocess.run(
            [str(elsewhere / "build" / "control_loop"), *bad], capture_output=True, text=True
        )
        assert (refused.returncode, refused.stdout) == (2, ""), (bad, refused)  # the loop never ran
        assert refused.stderr.startswith("control_loop: error: bad argument") and "usage:" in refused.stderr
    main = elsewhere / "loop" / "main.c"
    main.write_text(main.read_text() + "/* my change */\n")
    one_line_refusal(
        hybridgen(installed, "example", "--out", "loop", cwd=elsewhere),
        "loop/main.c: was edited since hybridgen wrote it",
    )
    assert main.read_text().endswith("/* my change */\n")
    (elsewhere / "mine").mkdir()
    (elsewhere / "mine" / "main.c").write_text("int main(void) { return 0; }\n")
    one_line_refusal(hybridgen(installed, "example", "--out", "mine", cwd=elsewhere), "is not empty")
    assert (elsewhere / "mine" / "main.c").read_text() == "int main(void) { return 0; }\n"


def test_the_examples_readme_builds_tuned_gains_as_a_pip_user_has_them(installed, elsewhere):
    """The README that `hybridgen example` copies shows GAINS= with a clone's paths
    (examples/control_loop, generated/...) only (pass 17: followed literally from the copy, make
    found no such folder). Its block's lines that are not marked '# in a clone' run as written
    from an unrelated folder (the tune line's gains.h written from the committed wall gains, as
    test_firmware does, instead of a 20 s search): the loop prints the file's gains and ends OK."""
    from hybridgen.analysis import tune

    assert hybridgen(installed, "example", "--out", "copy", cwd=elsewhere).returncode == 0
    readme = (elsewhere / "copy" / "README.md").read_text()
    block = next(b for b in readme.split("```sh\n")[1:] if "GAINS=" in b.split("```")[0]).split("```")[0]
    lines = [line.split("#")[0].strip() for line in block.splitlines() if "# in a clone" not in line]
    assert lines[0].startswith("hybridgen tune an_hollerbach_2r ") and lines[0].endswith("--out t"), lines
    assert not any("examples/" in line or "generated/" in line for line in lines[1:]), lines
    assert any(line.startswith("make -C loop ") and "GAINS=$PWD/t/gains.h" in line for line in lines), lines
    summary = committed_wall_summary(command=lines[0])
    (elsewhere / "t").mkdir()
    (elsewhere / "t" / "gains.h").write_text(tune.gains_header(summary))
    env = {**os.environ, "PATH": f"{installed}{os.pathsep}{os.environ['PATH']}"}
    ran = subprocess.run(
        ["bash", "-ec", "\n".join(lines[1:])], cwd=elsewhere, env=env, capture_output=True, text=True
    )
    assert ran.returncode == 0, (ran.stdout, ran.stderr)
    assert f"the gains of {elsewhere / 't' / 'gains.h'} (min_norm)" in ran.stdout, ran.stdout
    assert "\nOK: the held rows stayed within" in ran.stdout, ran.stdout


# --- item 3: optional dependencies, Ctrl-C --------------------------------------------------


def test_contact_without_mujoco_says_how_to_install_it(installed, elsewhere, tmp_path):
    """MuJoCo made unimportable (a module of that name that raises ImportError, first on the path):
    refused at once, with the extra's install command and the rendering's Debian package."""
    shadow = tmp_path / "no_mujoco"
    shadow.mkdir()
    (shadow / "mujoco.py").write_text("raise ImportError('simulated: mujoco is not installed')\n")
    result = subprocess.run(
        [str(installed / "hybridgen"), "contact", "panda", "--scenario", "table"],
        capture_output=True,
        text=True,
        cwd=elsewhere,
        env={**os.environ, "PYTHONPATH": str(shadow)},
    )
    one_line_refusal(
        result,
        "contact needs MuJoCo: pip install 'hybridgen[sim]' (or pip install 'mujoco<5,>=3.3')",
        "apt-get install libosmesa6",
    )
    assert sorted(p.name for p in elsewhere.iterdir()) == ["gen.py"]


@pytest.mark.parametrize(
    "args",
    [
        ["paper"],
        ["stability", "planar_3r"],
        ["safety", "panda"],
        ["contact", "panda", "--scenario", "table"],
        ["tune", "planar_3r", "--stiffness", "1e3:1e4"],
        ["certify", "an_hollerbach_2r", "--formulation", "min_norm", "--box", "q2=15deg:165deg"],
    ],
    ids=lambda args: args[0],
)
def test_a_command_that_draws_says_so_without_matplotlib(installed, elsewhere, tmp_path, args):
    """matplotlib is a core requirement; where it is missing all the same (pip's --no-deps) every
    command that draws refuses at once with the requirement to install, not in a traceback at
    its first figure after the work."""
    shadow = tmp_path / "no_matplotlib"
    shadow.mkdir()
    (shadow / "matplotlib.py").write_text("raise ImportError('simulated: matplotlib is not installed')\n")
    result = subprocess.run(
        [str(installed / "hybridgen"), *args],
        capture_output=True,
        text=True,
        cwd=elsewhere,
        env={**os.environ, "PYTHONPATH": str(shadow)},
    )
    one_line_refusal(
        result,
        f"{args[0]} needs matplotlib (its figures):",
        "pip install 'matplotlib<4,>=3.8' (a dependency of hybridgen, missing here)",
    )
    assert sorted(p.name for p in elsewhere.iterdir()) == ["gen.py"]


def _wait_for_the_compiler(group: int) -> None:
    """Until a compiler proper (cc1) runs in the process group ``group``: the middle of the work."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)
                name = fields[0].split("(", 1)[1]
            except (OSError, IndexError):
                continue  # the process ended while it was read
            if name.startswith("cc1") and int(fields[1].split()[2]) == group:
                return
        time.sleep(0.02)
    raise AssertionError("no compiler ran within 60 s")


@pytest.mark.parametrize(
    "delay, number, status, group",
    [(0.3, signal.SIGINT, 130, True), (None, signal.SIGINT, 130, True), (None, signal.SIGTERM, 143, False)],
)
def test_ctrl_c_exits_130_with_one_line_and_leaves_the_output_as_it_was(
    installed, elsewhere, delay, number, status, group
):
    """SIGINT to the whole process group, as a terminal's Ctrl-C (the compiler gets it too), during
    start-up (0.3 s) and during the work (once gcc's cc1 runs: a fixed 4 s was after the end on a
    machine that generates the Panda in 3.7 s), over
    an earlier output: exit 130, one line, the earlier output byte for byte, no staging left.
    SIGTERM to hybridgen alone, as ``kill`` or a process manager sends it: the same, exit 143
    (it used to end the process at once, leaving its staging folder)."""
    kit = elsewhere / "kit"
    kit.mkdir()
    for f in (ROOT / "generated" / "panda").iterdir():
        if f.suffix in (".c", ".h", ".json", ".mk", ".txt"):
            (kit / f.name).write_bytes(f.read_bytes())
    before = {f.name: f.read_bytes() for f in kit.iterdir()}
    process = subprocess.Popen(
        [str(installed / "hybridgen"), "codegen", "panda", "--out", "kit"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=elsewhere,
        start_new_session=True,
        # SIGINT as in a terminal: a shell's background job (how a CI script may run the suite)
        # inherits it ignored, and an ignored SIGINT stays ignored in the child
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    if delay is None:
        _wait_for_the_compiler(process.pid)
    else:
        time.sleep(delay)
    (os.killpg if group else os.kill)(process.pid, number)
    out, err = process.communicate(timeout=120)
    assert process.returncode == status, (process.returncode, err)
    assert err.strip().splitlines()[-1].startswith("hybridgen: interrupted") and "Traceback" not in err, err
    assert len([line for line in err.splitlines() if "warning" not in line]) == 1, err
    assert {f.name: f.read_bytes() for f in kit.iterdir()} == before
    assert sorted(p.name for p in elsewhere.iterdir()) == ["gen.py", "kit"]  # no .kit.*.tmp staging


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_during_the_swap_is_held_until_it_is_done(tmp_path, monkeypatch, number):
    """In-process: SIGINT (or SIGTERM) arriving while outdir carries files over and swaps is
    raised after the swap, so OUT is the whole new output (never half of each), and no staging
    folder is left."""
    from hybridgen.base import outdir, signals

    out = tmp_path / "out"
    with outdir.replacing(out, "probe") as staging:
        (staging / "a.txt").write_text("old")
    (out / "notes.txt").write_text("mine")  # carried over by _carry_over, where SIGINT arrives
    carry = outdir._carry_over

    def interrupted_carry(*args):
        os.kill(os.getpid(), number)
        carry(*args)

    monkeypatch.setattr(outdir, "_carry_over", interrupted_carry)
    with pytest.raises(signals.Terminated if number == signal.SIGTERM else KeyboardInterrupt):
        with outdir.replacing(out, "probe") as staging:
            (staging / "a.txt").write_text("new")
    assert (out / "a.txt").read_text() == "new" and (out / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


class _InterruptedArray(np.ndarray):
    """An array whose conversion for ctypes is where Ctrl-C lands: numpy's ndpointer.from_param
    (Python code, run by ctypes for each argument) reads .ctypes last."""

    @property
    def ctypes(self):
        raise KeyboardInterrupt  # what Python's SIGINT handler raises at that moment


def test_ctrl_c_inside_a_c_call_is_a_keyboard_interrupt(compiled, monkeypatch):
    """ctypes turns an exception of an argument's conversion, KeyboardInterrupt included, into
    ctypes.ArgumentError: seen as a 20-line traceback, exit 1, when Ctrl-C hit tune's batch calls.
    A bound function gives it back as KeyboardInterrupt (the CLI's exit 130)."""
    _, lib = compiled("an_hollerbach_2r")
    arguments = lib._arguments

    def interrupted(*args):
        c_args, results = arguments(*args)
        return [a.view(_InterruptedArray) if isinstance(a, np.ndarray) else a for a in c_args], results

    monkeypatch.setattr(lib, "_arguments", interrupted)
    with pytest.raises(KeyboardInterrupt):
        lib.fk(np.zeros(lib.nq))


# --- item 4: the Python API reads like Python ---------------------------------------------------


def test_help_of_the_package_shows_its_api():
    """load, Controller and the errors are imported on first use (PEP 562 __getattr__), which
    hid them from dir() and so from help(hybridgen): it showed only the package's layers."""
    import pydoc

    import hybridgen

    assert {"load", "Controller", "Library", "HybridgenError", "NotAKitError"} <= set(dir(hybridgen))
    text = pydoc.render_doc(hybridgen, renderer=pydoc.plaintext)
    assert "    load(folder" in text and "    class Controller(" in text, text[:3000]
    assert "hybridgen.load(" in text.split("PACKAGE CONTENTS")[0]  # the description shows a use


# --- item 10: packaging that keeps building; the paper's arm says what its data is -----------


def test_the_wheel_declares_an_spdx_licence_and_the_extras(installed):
    script = (
        "from importlib import metadata; m = metadata.metadata('hybridgen'); "
        "print(m['License-Expression']); print(sorted(m.get_all('Provides-Extra')))"
    )
    lines = subprocess.run(
        [str(installed / "python"), "-c", script], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    assert lines == ["Apache-2.0", str(["bench", "certify", "sim", "test", "tune"])]


def test_the_paper_arm_says_its_inertias_are_planar(tmp_path):
    from hybridgen.arm import armfile

    path = ROOT / "arms" / "an_hollerbach_2r.yaml"
    arm = armfile.load(path)
    assert len(arm.warnings) == 1 and "inertia_data: note: planar data" in arm.warnings[0], arm.warnings
    # named as the bundled arm it is, not by its path inside the installed package (pass 14)
    assert arm.warnings[0].startswith("bundled an_hollerbach_2r.yaml:"), arm.warnings
    copy = tmp_path / "an_hollerbach_2r.yaml"  # a user's copy is named by its path
    copy.write_bytes(path.read_bytes())
    assert armfile.load(copy).warnings[0].startswith(f"{copy}:")
    with pytest.raises(armfile.ArmFileError, match=r"planar data \(Izz only\) is no rigid body's tensor"):
        armfile.load(path, strict_inertia=True)
    text = path.read_text().replace("inertia: [0, 0, 8.095, 0, 0, 0]", "inertia: [1, 0, 8.095, 0, 0, 0]")
    with pytest.raises(armfile.ArmFileError, match=r"planar gives only Izz"):
        armfile.parse(text.encode(), "paper.yaml")


# --- item 8: nothing a user reviewed is lost ----------------------------------------------------


def test_import_out_writes_whole_and_never_replaces_a_reviewed_file(installed, two_link):
    args = ("import", "two_link.urdf", *CHAIN, "--name", "arm2", "--out", "arms/arm2.yaml")
    first = hybridgen(installed, *args, cwd=two_link)
    assert first.returncode == 0, first.stderr
    written = (two_link / "arms" / "arm2.yaml").read_text()
    assert "\nname: arm2\n" in written
    again = hybridgen(installed, *args, cwd=two_link)  # its own, unedited output: replaced
    assert again.returncode == 0 and (two_link / "arms" / "arm2.yaml").read_text() == written
    reviewed = written.replace("mass: 2", "mass: 2.5")
    (two_link / "arms" / "arm2.yaml").write_text(reviewed)
    one_line_refusal(hybridgen(installed, *args, cwd=two_link), "arms/arm2.yaml: was edited since", "--force")
    typo = hybridgen(
        installed,
        "import",
        "two_link.urdf",
        "--base",
        "base",
        "--tip",
        "tpi",
        "--out",
        "arms/arm2.yaml",
        "--force",
        cwd=two_link,
    )
    assert typo.returncode == 2 and (two_link / "arms" / "arm2.yaml").read_text() == reviewed  # not emptied
    (two_link / "mine.yaml").write_text("name: mine\n")
    one_line_refusal(
        hybridgen(installed, *args[:-1], "mine.yaml", "--force", cwd=two_link),
        "was not written by hybridgen import",
    )
    assert (two_link / "mine.yaml").read_text() == "name: mine\n"
    forced = hybridgen(installed, *args, "--force", cwd=two_link)
    assert forced.returncode == 0 and (two_link / "arms" / "arm2.yaml").read_text() == written
    assert sorted(p.name for p in (two_link / "arms").iterdir()) == ["arm2.yaml"]  # no staging left


@pytest.mark.parametrize(
    "made_from, says",
    [
        (
            "arm.yaml",
            "was generated from another version of arm.yaml (sha256 000000000000..., the "
            "file's now is {sha}...; edited since?): codegen it again into {folder}, or leave --library out "
            "to generate a fresh one",
        ),
        ("other.yaml", "was generated from other.yaml, not from {arm}"),
    ],
)
def test_a_library_of_an_edited_arm_file_is_refused_saying_so(tmp_path, made_from, says):
    """A reviewed arm file edited after its codegen: --library's refusal said 'was not generated
    from arm.yaml', which it was, before the edit."""
    from types import SimpleNamespace

    from hybridgen.arm import armfile
    from hybridgen.cli.options import library

    arm_path, folder = tmp_path / "arm.yaml", tmp_path / "kit"
    arm_path.write_text((ROOT / "arms" / "planar_3r.yaml").read_text() + "# reviewed\n")
    folder.mkdir()
    manifest = {"arm_sha256": "0" * 64, "source": {"file": made_from}, "functions": []}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    arm = armfile.load(arm_path)
    with pytest.raises(ValueError) as refused:
        library(
            SimpleNamespace(library=str(folder), arm=str(arm_path)), arm, tmp_path / "x", ValueError, "fk"
        )
    expected = says.format(
        sha=hashlib.sha256(arm_path.read_bytes()).hexdigest()[:12], folder=folder, arm=arm_path
    )
    assert str(refused.value) == f"--library {folder} {expected}"


def test_codegen_refuses_to_discard_a_hand_edited_source(installed, elsewhere):
    """The committed kit as an earlier output: its manifest records each source's sha256."""
    kit = elsewhere / "kit"
    kit.mkdir()
    for f in (ROOT / "generated" / "an_hollerbach_2r").iterdir():
        if f.suffix in (".c", ".h", ".json", ".mk", ".txt"):
            (kit / f.name).write_bytes(f.read_bytes())
    header = kit / "an_hollerbach_2r.h"
    header.write_text(header.read_text() + "/* my fix */\n")
    one_line_refusal(
        hybridgen(installed, "codegen", "an_hollerbach_2r", "--out", "kit", cwd=elsewhere),
        "kit/an_hollerbach_2r.h: was edited since hybridgen wrote it",
        "pass --force to discard the edit",
    )
    assert header.read_text().endswith("/* my fix */\n")


def test_every_output_records_its_files_and_force_discards_an_edit(tmp_path):
    """In-process, any kind of output: the manifest's sha256 of each file (hashlib of the bytes
    written, the reference), an edit refused, --force replacing it, a removed file not an edit."""
    import hashlib
    import json

    from hybridgen.base import outdir

    out = tmp_path / "out"
    with outdir.replacing(out, "probe") as staging:
        (staging / "report.md").write_text("result\n")
        (staging / "data.json").write_text("{}\n")
    spec = json.loads((out / "manifest.json").read_text())
    assert spec["sha256"] == {
        "report.md": hashlib.sha256(b"result\n").hexdigest(),
        "data.json": hashlib.sha256(b"{}\n").hexdigest(),
    }
    (out / "report.md").write_text("result, annotated\n")
    with pytest.raises(outdir.OutputError, match="report.md: was edited since hybridgen wrote it"):
        outdir.check(out, "probe")
    with outdir.replacing(out, "probe", force=True) as staging:
        (staging / "report.md").write_text("new\n")
    assert (out / "report.md").read_text() == "new\n"
    (out / "report.md").unlink()
    assert outdir.check(out, "probe") is not None  # removed, not edited: replaceable


def test_committed_kits_record_the_sha256_of_their_sources():
    """Every committed kit's manifest holds the sha256 of each source as committed (coreutils'
    sha256sum the reference), machine-independent files only: not footprint.json nor the .so."""
    import json
    import shutil

    if shutil.which("sha256sum") is None:
        pytest.skip("sha256sum (coreutils) not found")
    for kit in sorted(p for p in (ROOT / "generated").iterdir() if (p / "manifest.json").is_file()):
        recorded = json.loads((kit / "manifest.json").read_text())["sha256"]
        assert "footprint.json" not in recorded and not any(name.endswith(".so") for name in recorded)
        listing = subprocess.run(
            ["sha256sum", *sorted(recorded)], cwd=kit, capture_output=True, text=True, check=True
        ).stdout
        assert dict(reversed(line.split()) for line in listing.splitlines()) == recorded, kit.name


def test_tune_figure_counts_in_whole_numbers(tmp_path, monkeypatch):
    """tune.png's histograms count configurations: the count axis has whole-number ticks even
    for a handful of configurations (matplotlib's default would tick 0.5, 1.5, ...)."""
    import matplotlib.pyplot as plt

    from hybridgen.analysis import tune

    figures = []
    monkeypatch.setattr(plt, "close", figures.append)  # keep the figure to read its axes
    summary = {
        "defaults": {"name": "defaults (1/trace)"},
        "_per_configuration": [np.array([0.9, 0.95, 0.97]), np.array([0.99, 0.999])],
        "period": 1e-3,
        "arm": "a",
        "evidence": {"configurations": 3},
    }
    tune.figure(summary, tmp_path / "tune.png")
    for ax in figures[0].axes:
        low, high = ax.get_ylim()
        # major and minor (1, then 2, 3 on a log axis); the locators list ticks out of view too
        ticks = [t for t in [*ax.get_yticks(), *ax.get_yticks(minor=True)] if low <= t <= high]
        assert low > 0.5 and len(ticks) >= 2 and all(t == round(t) for t in ticks), (low, high, ticks)


@pytest.mark.parametrize(
    "kit, says",
    [
        ("planar_3r", "is a kit of the arm planar_3r; paper reproduces the paper's own arm an_hollerbach_2r"),
        ("edited", "is a kit of an edited an_hollerbach_2r"),
        ("missing", "does not exist: give a folder of `hybridgen codegen an_hollerbach_2r`"),
        ("file", "is a file, not a folder: give a folder of `hybridgen codegen an_hollerbach_2r`"),
    ],
)
def test_paper_folder_of_another_arm_is_one_line(tmp_path, capsys, kit, says):
    """`paper --folder` with a kit of the user's own 2-link arm was 'internal error, the generated
    C did not compile' (gcc on an_hollerbach_2r.c, a file the kit never had), exit 1."""
    from hybridgen.cli.app import main

    folder = tmp_path / "kit"
    if kit == "file":  # the arm file given for the folder
        folder.write_text((ROOT / "arms" / "an_hollerbach_2r.yaml").read_text())
    elif kit != "missing":
        source = ROOT / "generated" / ("planar_3r" if kit == "planar_3r" else "an_hollerbach_2r")
        folder.mkdir()
        manifest = json.loads((source / "manifest.json").read_text())
        if kit == "edited":
            manifest["arm_sha256"] = "0" * 64
        (folder / "manifest.json").write_text(json.dumps(manifest))
    assert main(["paper", "--folder", str(folder), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith(f"hybridgen: error: --folder {folder} "), err
    assert says in err, err
    if kit not in ("missing", "file"):  # the way on: the commands that take any arm
        assert "for your arm: hybridgen stability ARM, hybridgen certify ARM" in err, err
        assert sorted(p.name for p in folder.iterdir()) == ["manifest.json"]  # nothing compiled into it
    assert not (tmp_path / "out").exists()  # nothing written either


def test_paper_folder_takes_the_committed_kit_of_the_paper_arm():
    """The refusal above must not refuse `make paper`'s own --folder generated/an_hollerbach_2r."""
    from hybridgen.cli.analyses import _paper_folder

    _paper_folder(ROOT / "generated" / "an_hollerbach_2r", "an_hollerbach_2r")
