"""codegen writes only into a folder that is new, empty or its own earlier output: every other
OUT is refused with one line naming it, exit 2, and nothing on disk changed (bytes and mode
bits); folders and files get the user's umask."""

import os
import stat

import pytest

from conftest import ROOT
from hybridgen.cli import app as cli

ARM = str(ROOT / "arms" / "an_hollerbach_2r.yaml")


def snapshot(folder):
    """path -> (mode bits, bytes or None for a folder) of everything below ``folder``."""
    out = {}
    for path in sorted(folder.rglob("*")):
        info = path.lstat()
        out[str(path.relative_to(folder))] = (
            stat.S_IMODE(info.st_mode),
            None if path.is_dir() else path.read_bytes(),
        )
    return out


def run(capsys, *args):
    status = cli.main(["codegen", ARM, *args])
    captured = capsys.readouterr()
    return status, captured.err


@pytest.fixture
def user_tree(tmp_path):
    """A user's folder with sources, notes, a git clone and an unusual mode."""
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("call the vendor\n")
    (tmp_path / "clone" / ".git").mkdir(parents=True)
    (tmp_path / "clone" / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (tmp_path / "clone" / "main.c").write_text("int main(void) { return 0; }\n")
    (tmp_path / "README.md").write_text("# mine\n")
    os.chmod(tmp_path / "README.md", 0o600)
    (tmp_path / "generated" / "other").mkdir(parents=True)
    return tmp_path


@pytest.mark.parametrize(
    "out, reason",
    [
        ("notes", "is not empty"),
        ("clone", "is not empty"),
        ("README.md", "is a file"),
        (".", "is the current folder"),
        ("..", "contains it"),
        ("link", "symbolic link"),
    ],
)
def test_refused_out_changes_nothing(user_tree, capsys, monkeypatch, out, reason):
    (user_tree / "link").symlink_to(user_tree / "notes")
    monkeypatch.chdir(user_tree)
    before = snapshot(user_tree)
    status, err = run(capsys, "--out", out)
    assert status == 2 and reason in err and out in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert snapshot(user_tree) == before


def test_out_of_the_current_folder_says_where_to_run_from(tmp_path, capsys, monkeypatch):
    """Rerunning codegen inside its own kit (as its header's regenerate line invites): the
    refusal names the folder to run from and the --out to give there (new-user pass 13)."""
    assert run(capsys, "--out", str(tmp_path / "kit"))[0] == 0
    monkeypatch.chdir(tmp_path / "kit")
    status, err = run(capsys, "--out", ".")
    assert status == 2 and f"run the command from {tmp_path.resolve()} with --out kit" in err, err


def test_folder_of_outputs_refused(tmp_path, capsys):
    """OUT = generated/ itself (it holds the outputs of every bundled arm) is refused."""
    generated = tmp_path / "generated"
    assert run(capsys, "--out", str(generated / "an_hollerbach_2r"))[0] == 0
    assert run(capsys, "--out", str(generated / "copy"))[0] == 0
    before = snapshot(tmp_path)
    status, err = run(capsys, "--out", str(generated))
    assert status == 2 and "holds hybridgen outputs (an_hollerbach_2r, copy)" in err, err
    assert snapshot(tmp_path) == before


def test_repository_root_refused(capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    status, err = run(capsys, "--out", str(ROOT))
    assert status == 2 and str(ROOT) in err and "is not empty" in err


def test_a_manifest_of_another_kind_is_not_ours(tmp_path, capsys):
    """A folder whose manifest.json hybridgen did not write (or wrote for a report) is refused."""
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "manifest.json").write_text('{"name": "their tool"}')
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper" / "manifest.json").write_text(
        '{"generator": "hybridgen 0.1.0", "kind": "paper", "files": []}'
    )
    before = snapshot(tmp_path)
    assert run(capsys, "--out", str(tmp_path / "theirs"))[0] == 2
    status, err = run(capsys, "--out", str(tmp_path / "paper"))
    assert status == 2 and "paper output" in err
    assert snapshot(tmp_path) == before


def test_new_and_empty_folders_get_the_umask(tmp_path, capsys):
    old = os.umask(0o022)
    try:
        (tmp_path / "empty").mkdir()
        for out in (tmp_path / "new" / "deeper", tmp_path / "empty"):
            assert run(capsys, "--out", str(out))[0] == 0
            assert stat.S_IMODE(out.stat().st_mode) == 0o755
            for f in out.iterdir():
                want = 0o755 if f.suffix == ".so" else 0o644
                assert stat.S_IMODE(f.stat().st_mode) == want, f
        os.umask(0o077)
        assert run(capsys, "--out", str(tmp_path / "private"))[0] == 0
        assert stat.S_IMODE((tmp_path / "private").stat().st_mode) == 0o700
    finally:
        os.umask(old)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "new", "private"]  # no staging left


def test_regenerating_replaces_only_what_hybridgen_wrote(tmp_path, capsys):
    out = tmp_path / "arm"
    assert run(capsys, "--out", str(out))[0] == 0
    (out / "notes.txt").write_text("tuned kp on the real arm\n")
    (out / "build").mkdir()
    (out / "build" / "main.o").write_bytes(b"\x7fELF")
    (out / "an_hollerbach_2r.c").write_text("stale\n")  # ours, edited by hand: refused, then --force
    status, err = run(capsys, "--out", str(out))
    assert status == 2 and "an_hollerbach_2r.c: was edited since hybridgen wrote it" in err, err
    assert (out / "an_hollerbach_2r.c").read_text() == "stale\n"
    assert run(capsys, "--out", str(out), "--force")[0] == 0
    assert (out / "notes.txt").read_text() == "tuned kp on the real arm\n"
    assert (out / "build" / "main.o").read_bytes() == b"\x7fELF"
    assert (out / "an_hollerbach_2r.c").read_text().startswith("/*")
    assert (out / "liban_hollerbach_2r.so").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm"]


def test_default_out_is_generated_name(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["codegen", "an_hollerbach_2r"]) == 0  # a bundled arm by name
    assert (tmp_path / "generated" / "an_hollerbach_2r" / "manifest.json").exists()
    assert cli.main(["codegen", "an_hollerbach_2r"]) == 0  # again: its own output
