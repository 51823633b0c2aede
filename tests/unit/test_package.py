"""The catkin package's own files: what CMakeLists.txt, setup.py and the launch files promise."""
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_every_python_script_is_installed_by_cmake():
    cmake = (ROOT / "CMakeLists.txt").read_text()
    block = re.search(r"catkin_install_python\(PROGRAMS(.*?)DESTINATION", cmake, re.S).group(1)
    listed = set(block.split())
    scripts = {f"scripts/{p.name}" for p in (ROOT / "scripts").iterdir()
               if p.is_file() and p.read_text().startswith("#!/usr/bin/env python3")}
    assert scripts == listed


def test_every_script_is_executable():
    for path in (ROOT / "scripts").iterdir():
        assert path.stat().st_mode & 0o111, f"{path} is not executable"


def test_setup_py_lists_every_subpackage():
    setup = (ROOT / "setup.py").read_text()
    listed = set(re.sub(r'[\s"]', "", re.search(r"packages=\[(.*?)\]", setup, re.S).group(1)).split(","))
    found = {".".join(p.parent.relative_to(ROOT / "src").parts) for p in (ROOT / "src").rglob("__init__.py")}
    assert found == listed - {""}


def test_package_xml_is_format_3():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.find("name").text == "hybrid_vs"


@pytest.mark.parametrize("launch", sorted((ROOT / "launch").glob("*.launch")), ids=lambda p: p.name)
def test_every_launch_arg_has_a_doc(launch):
    root = ET.parse(launch).getroot()
    for arg in root.findall("arg"):
        if arg.get("name").startswith("_check_"):
            continue  # internal validation args
        assert arg.get("doc"), f"{launch.name}: arg {arg.get('name')} has no doc"


def test_rostests_have_time_limits():
    tests = sorted(ROOT.glob("tests/*.test"))
    assert tests
    for path in tests:
        for test in ET.parse(path).getroot().iter("test"):
            assert float(test.get("time-limit", "0")) > 0, f"{path.name}: {test.get('test-name')} has no time-limit"


def test_catkin_lint_finds_no_problem():
    lint = shutil.which("catkin_lint")
    assert lint, "catkin_lint is missing (make installs it)"
    linked = ROOT / ".ws" / "src" / "hybrid_vs"  # the workspace's link: a path named as the package
    assert linked.is_dir(), "no .ws/src/hybrid_vs: run make first"
    out = subprocess.run([lint, "--strict", "-W2", str(linked)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "found 0 problems" in out.stdout + out.stderr
