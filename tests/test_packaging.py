"""The distribution: a wheel installed in a fresh venv loads the grammar; the core stays light."""

import os
import subprocess
import sys
import sysconfig
import textwrap
import venv

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_import_rdr_advice_does_not_import_torch_pymunk_or_pygame():
    code = ("import sys, rdr_advice, rdr_advice.cli; import rdr_advice.cli as c; c.build_parser(); "
            "bad = [m for m in ('torch', 'pymunk', 'pygame') if m in sys.modules]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.slow
def test_wheel_in_a_fresh_venv_loads_the_grammar(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(wheels), ROOT], check=True, cwd=tmp_path)
    (wheel,) = wheels.glob("rdr_advice-*.whl")
    env_dir = tmp_path / "fresh"
    venv.create(env_dir, with_pip=False)
    fresh_python = env_dir / "bin" / "python"
    fresh_site = subprocess.run([str(fresh_python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                capture_output=True, text=True, check=True).stdout.strip()
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", fresh_site,
                    str(wheel)], check=True)
    # the fresh venv gets the wheel; its dependencies (lark, numpy) come from ours, appended last
    deps = sysconfig.get_paths()["purelib"]
    code = textwrap.dedent(f"""
        import sys
        sys.path.append({deps!r})
        import rdr_advice, grammars
        assert rdr_advice.__file__.startswith({fresh_site!r}), rdr_advice.__file__
        kb = rdr_advice.loads('features {{ x: bool }}\\nactions {{ a }}\\nrule r: if x then a\\n')
        from rdr_advice.language import parse_command_tree  # the REPL's start symbol
        assert parse_command_tree('rule if x then a').children[0].data == 'rule_cmd'
        print(kb.classify({{'x': True}}).action, grammars.__file__.startswith({fresh_site!r}))
    """)
    out = subprocess.run([str(fresh_python), "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["a", "True"]
