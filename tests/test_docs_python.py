"""docs/python.md's snippet runs as the page says: as a script from the repository root."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_python_page_runs_as_a_script(tmp_path):
    code = re.search(r"```python\n(.*?)```", (ROOT / "docs" / "python.md").read_text(), re.S).group(1)
    script = tmp_path / "example.py"
    # the page writes under results/; here under the test's own folder
    script.write_text(code.replace('"results/', f'"{tmp_path.as_posix()}/results/').replace(
        'load_scenario("scenarios/', f'load_scenario("{ROOT.as_posix()}/scenarios/'))
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    lines = result.stdout.splitlines()
    assert lines[0].startswith("success") and "dwarf 1/1" in lines
    assert lines[-1].endswith("report.html") and Path(lines[-1]).is_file()
