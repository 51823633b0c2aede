#!/usr/bin/env bash
# Runs every rostest (tests/*.test) and the launch-file checks through catkin, then prints a
# summary line. Usage: tests/run_ros_tests.sh WORKSPACE. rviz's screenshot lands in
# WORKSPACE/build/test_results/hybrid_vs/rviz_workcell.png.
set -uo pipefail
ws="$1"
log="$ws/run_tests.log"
results="$ws/build/test_results/hybrid_vs"
rm -rf "$results"
echo "rostest: running (log: $log)"
# Under a virtual X display: tests/integration.test brings rviz up and takes its screenshot.
(cd "$ws" && xvfb-run -a -s "-screen 0 1280x800x24" catkin_make run_tests_hybrid_vs -j1 > "$log" 2>&1)
build_rc=$?
summary=$(catkin_test_results "$ws/build/test_results" 2>&1)
rc=$?
printf '%s\n' "$summary" | grep -vE '^\s*$' | tail -n 25
n_tests=$(printf '%s\n' "$summary" | sed -n 's/^Summary: \([0-9]*\) tests, \([0-9]*\) errors, \([0-9]*\) failures.*/\1/p')
n_err=$(printf '%s\n' "$summary" | sed -n 's/^Summary: \([0-9]*\) tests, \([0-9]*\) errors, \([0-9]*\) failures.*/\2/p')
n_fail=$(printf '%s\n' "$summary" | sed -n 's/^Summary: \([0-9]*\) tests, \([0-9]*\) errors, \([0-9]*\) failures.*/\3/p')
n_tests=${n_tests:-0}; n_err=${n_err:-0}; n_fail=${n_fail:-0}
bad=$((n_err + n_fail))
if [ "$build_rc" -ne 0 ] || [ "$rc" -ne 0 ] || [ "$n_tests" -eq 0 ]; then
  echo "--- tail of $log ---"; tail -n 60 "$log"
  [ "$n_tests" -eq 0 ] && echo "rostest: no test ran" && bad=$((bad + 1))
fi
# what each failing test said (its assertion), then the failing tests by name, last, where a
# truncated log still shows them
python3 - "$results" <<'PY'
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
for path in sorted(Path(sys.argv[1]).rglob("*.xml")):
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        print(f"rostest: {path.name}: unreadable result ({err})")
        continue
    for case in root.iter("testcase"):
        for bad in list(case.findall("failure")) + list(case.findall("error")):
            text = (bad.get("message") or "") + "\n" + (bad.text or "")
            lines = [line for line in text.strip().splitlines() if line.strip()][-15:]
            print(f"rostest: {case.get('classname', '')}/{case.get('name', '')} said:")
            print("\n".join("    " + line[:300] for line in lines))
PY
grep -hE '\]\[(FAILURE|ERROR)\]' "$log" | sort -u | sed 's/^/rostest: failed: /'
echo "rostest: $((n_tests - bad < 0 ? 0 : n_tests - bad)) passed, $bad failed"
[ "$bad" -eq 0 ] && [ "$rc" -eq 0 ]
