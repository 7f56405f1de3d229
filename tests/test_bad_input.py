"""Bad input (issue 11): one line on stderr naming the field and what is allowed, exit 2, nothing written."""

from __future__ import annotations

import os
from pathlib import Path

from tests.cli_inproc import assert_user_error, cli


# ---------------------------------------------------------------- typer/click usage errors: one line, exit 2
def test_unknown_option_is_one_line():
    line = assert_user_error(cli("evaluate", "--robt", "hexapod"), "--robt", "--robot", "modgait evaluate --help")
    assert "╭" not in line


def test_bad_value_unknown_command_missing_argument():
    assert_user_error(cli("bench", "--n", "abc"), "'--n'", "integer")
    assert_user_error(cli("frobnicate"), "frobnicate")
    assert_user_error(cli("resume"), "Missing argument", "run")
    assert_user_error(cli("render", "--size"), "--size", "requires an argument")


def test_no_command_prints_help_and_one_error_line():
    res = cli()
    assert_user_error(res, "no command given")
    assert "optimize" in res.out and "evaluate" in res.out


def test_help_still_exits_0():
    res = cli("evaluate", "--help")
    assert res.code == 0 and "--robot" in res.out and res.err == ""


# ---------------------------------------------------------------- MuJoCo's log file
def test_no_mujoco_log_in_working_directory(tmp_path: Path):
    import mujoco

    from modgait.sim import mujoco_backend  # noqa: F401  (installs the handler)

    xml = '<mujoco><worldbody><body pos="nan 0 0"><geom size="0.1"/></body></worldbody></mujoco>'
    old = Path.cwd()
    os.chdir(tmp_path)
    try:
        mujoco.MjModel.from_xml_string(xml)  # MuJoCo warns about the NaN (its default handler writes the log)
    finally:
        os.chdir(old)
    assert list(tmp_path.iterdir()) == []
